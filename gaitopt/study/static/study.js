// The viewer study as a jsPsych timeline: tutorial, quiz (repeated until passed), training, one
// rating page per gait in the participant's own order with attention checks between them,
// demographics, and the completion code. The server owns the order and every answer: each answer
// is POSTed as it is given (one at a time, in order), and a returning participant (same link or
// same browser) continues with what is still unanswered.
//
// Why survey-html-form for the rating page and not survey-likert + survey-text: the study put the
// animation, the 1-7 rating and the required typed explanation on one page per gait; the likert and
// text plugins are one trial each, which would split that page in two.
"use strict";

const api = async (path, body) => {
  const response = await fetch(path, {
    method: body === undefined ? "GET" : "POST",
    headers: body === undefined ? {} : { "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
    credentials: "same-origin",
  });
  const data = await response.json();
  return { status: response.status, data };
};

const escapeHtml = (text) =>
  String(text).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);

function showError(message) {
  const box = document.getElementById("study-error");
  box.textContent = message;
  box.hidden = false;
}

// Answers go to the server one after another; a network failure is retried, a 409 (already
// stored, e.g. after a resume) is fine, anything else is shown.
let queue = Promise.resolve();
let pending = 0;
function send(body) {
  pending += 1;
  document.body.dataset.pending = pending;
  queue = queue.then(async () => {
    for (let attempt = 0; attempt < 5; attempt += 1) {
      try {
        const { status, data } = await api("api/answers", body);
        if (status !== 200 && status !== 409) showError(`Your answer was not saved: ${data.error}`);
        break;
      } catch (err) {
        await new Promise((resolve) => setTimeout(resolve, 500 * (attempt + 1)));
        if (attempt === 4) showError("Your answer could not be sent; check your connection.");
      }
    }
    pending -= 1;
    document.body.dataset.pending = pending;
  });
  return queue;
}

function media(config, gait) {
  const src = escapeHtml(gait[config.media] || gait.animation);
  if (config.media === "mp4") {
    return `<video class="gait-media" src="${src}" width="384" height="256" autoplay loop muted playsinline></video>`;
  }
  if (config.media === "gif") return `<img class="gait-media" src="${src}" width="384" height="256" alt="the robot walking">`;
  return `<iframe class="gait-media" src="${src}" width="560" height="360" title="the robot walking"></iframe>`;
}

function quizTrials(config, state) {
  let attempts = state.quiz_attempts;
  let passed = false;
  const names = config.quiz.map((_, i) => `quiz${i + 1}`);
  const quiz = {
    type: jsPsychSurveyMultiChoice,
    preamble: "<h2>Quiz</h2>",
    questions: config.quiz.map((q, i) => ({ prompt: q.prompt, options: q.options, required: true, name: names[i] })),
    data: { page: "quiz" },
    on_finish: (data) => {
      attempts += 1;
      passed = config.quiz.every((q, i) => data.response[names[i]] === q.answer);
      send({ participant: state.participant, kind: "quiz", item: String(attempts), value: data.response });
    },
  };
  const retry = {
    timeline: [
      {
        type: jsPsychHtmlButtonResponse,
        stimulus: "<p>Not quite. Please read the explanation again and retry the quiz.</p>",
        choices: ["Retry"],
        data: { page: "quiz-retry" },
      },
    ],
    conditional_function: () => !passed,
  };
  return [{ timeline: [quiz, retry], loop_function: () => !passed }];
}

function trainingTrial(config) {
  const pages = config.gaits.map(
    (g) =>
      `<p class="gait-label">${escapeHtml(g.label)}</p><p>${escapeHtml(g.meaning)}</p>` +
      `<p><i>Example: "${escapeHtml(g.sentence)}"</i></p>${media(config, g)}`,
  );
  pages.unshift(
    "<h2>Training</h2><p>You will now see each way of walking with its label, the label's " +
      "meaning and an example of its use. The table of labels stays available from the " +
      '"Label table" link at the top of every page.</p>',
  );
  return { type: jsPsychInstructions, pages, show_clickable_nav: true, data: { page: "training" } };
}

function ratingTrial(config, state, gait, number) {
  const r = config.rating;
  const scale = Array.from({ length: r.scale }, (_, i) => i + 1)
    .map((v) => `<label><input type="radio" name="rating" value="${v}" required>${v}</label>`)
    .join("");
  const html =
    `<p>${r.prompt.replace("{label}", escapeHtml(gait.label))}</p>` +
    `<div class="rating-scale" data-gait="${escapeHtml(gait.key)}">${scale}</div>` +
    `<div class="rating-ends"><span>${escapeHtml(r.low)}</span><span>${escapeHtml(r.high)}</span></div>` +
    `<p>${escapeHtml(r.explain_prompt)}</p>` +
    '<textarea class="explanation" name="explanation" required ' +
    "oninput=\"this.setCustomValidity(this.value.trim() ? '' : 'Please explain your rating.')\"></textarea>";
  return {
    type: jsPsychSurveyHtmlForm,
    preamble: `<p>Gait ${number} of ${config.gaits.length}</p>${media(config, gait)}`,
    html,
    data: { page: "rating", gait: gait.key },
    on_finish: (data) => {
      const value = { rating: Number(data.response.rating), explanation: data.response.explanation };
      send({ participant: state.participant, kind: "rating", item: gait.key, value });
    },
  };
}

function checkTrial(state, check) {
  return {
    type: jsPsychSurveyMultiChoice,
    questions: [{ prompt: check.prompt, options: check.options, required: true, name: check.id }],
    data: { page: "check", check: check.id },
    on_finish: (data) => {
      send({ participant: state.participant, kind: "check", item: check.id, value: data.response[check.id] });
    },
  };
}

function demographicsTrial(state, questions) {
  const html = questions
    .map((d) => {
      const name = escapeHtml(d.id);
      const field = d.options
        ? `<select name="${name}"><option value=""></option>${d.options
            .map((o) => `<option>${escapeHtml(o)}</option>`)
            .join("")}</select>`
        : `<input type="text" name="${name}" maxlength="200">`;
      return `<p>${escapeHtml(d.prompt)}</p>${field}`;
    })
    .join("");
  return {
    type: jsPsychSurveyHtmlForm,
    preamble: "<h2>About you</h2>",
    html: `<div class="demographics">${html}</div>`,
    data: { page: "demographics" },
    on_finish: (data) => {
      for (const d of questions) {
        send({ participant: state.participant, kind: "demographic", item: d.id, value: data.response[d.id] || "" });
      }
    },
  };
}

function timeline(config, state) {
  const answered = (kind, item) => state.answered[kind].includes(item);
  const gaits = Object.fromEntries(config.gaits.map((g) => [g.key, g]));
  const out = [];
  if (!state.quiz_passed) {
    if (config.tutorial.length) {
      out.push({ type: jsPsychInstructions, pages: config.tutorial, show_clickable_nav: true, data: { page: "tutorial" } });
    }
    if (config.quiz.length) out.push(...quizTrials(config, state));
    out.push(trainingTrial(config));
  }
  state.order.forEach((key, i) => {
    if (!answered("rating", key)) out.push(ratingTrial(config, state, gaits[key], i + 1));
    for (const check of config.attention_checks) {
      if (check.after === i + 1 && !answered("check", check.id)) out.push(checkTrial(state, check));
    }
  });
  const open = config.demographics.filter((d) => !answered("demographic", d.id));
  if (open.length) out.push(demographicsTrial(state, open));
  return out;
}

function showCode(config, code) {
  const el = document.getElementById("study");
  el.innerHTML =
    `<div class="jspsych-content"><p>${escapeHtml(config.completion)}</p>` +
    `<p id="completion-code" class="completion-code">${escapeHtml(code)}</p></div>`;
}

async function finish(config, state) {
  await queue;
  const { status, data } = await api("api/complete", { participant: state.participant });
  if (status === 200) showCode(config, data.completion_code);
  else showError(`The study could not be completed: ${data.error}`);
}

async function main() {
  const { data: config } = await api("api/config");
  // A researcher may delete a section from study.json: an absent list is an empty one.
  for (const name of ["tutorial", "quiz", "attention_checks", "demographics"]) config[name] = config[name] || [];
  document.getElementById("study-title").textContent = config.title;
  document.title = config.title;
  const params = new URLSearchParams(window.location.search);
  // The link's other parameters (e.g. PROLIFIC_PID, workerId) are kept with a new participant.
  const external = Object.fromEntries([...params].filter(([name]) => name !== "p"));
  const { status, data: state } = await api("api/participants", {
    participant: params.get("p") || undefined,
    external,
  });
  if (status !== 200) return showError(state.error);
  // The link with ?p= resumes this participant in any browser.
  params.set("p", state.participant);
  window.history.replaceState(null, "", `${window.location.pathname}?${params}`);
  document.body.dataset.participant = state.participant;
  if (state.completed) return showCode(config, state.completion_code);
  const trials = timeline(config, state);
  if (!trials.length) return finish(config, state); // everything answered before a restart
  const jsPsych = initJsPsych({ display_element: "study", on_finish: () => finish(config, state) });
  jsPsych.run(trials);
}

main().catch((err) => showError(`The study could not start: ${err}`));
