// The viewer study as a jsPsych timeline: consent, tutorial, quiz (repeated until passed),
// training, one page per gait in the participant's own order with attention checks between them,
// demographics, and the completion code. The server owns the orders and every answer: each answer
// is POSTed as it is given (one at a time, in order), and a returning participant (same link or
// same browser) continues with what is still unanswered.
//
// A gait's page follows the study's design: "rating" (its own label, 1-7: the study's question),
// "all-labels" (every label, 1-7) or "forced-choice" (which label fits best). Labels are listed in
// the participant's own label order, drawn by the server.
//
// Mechanical Turk's ExternalQuestion opens the page with assignmentId, hitId, workerId and
// turkSubmitTo. While the worker previews the HIT, assignmentId is ASSIGNMENT_ID_NOT_AVAILABLE:
// the page then shows only a description (no participant is made, nothing is asked). At the end
// the page shows the completion code and a button that POSTs the assignment to
// turkSubmitTo/mturk/externalSubmit, if turkSubmitTo is one of the study's "mturk"."submit_to"
// origins (so a crafted link cannot send it elsewhere).
//
// Why survey-html-form for the gait's page and not survey-likert + survey-text: the study put the
// animation, the answer and the required typed explanation on one page per gait; the likert and
// text plugins are one trial each, which would split that page in two.
"use strict";

const PREVIEW = "ASSIGNMENT_ID_NOT_AVAILABLE";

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

function consentTrial(config, state, onAnswer) {
  const c = config.consent;
  return {
    type: jsPsychHtmlButtonResponse,
    stimulus: `<div class="consent">${c.text}</div>`,
    choices: [c.agree, c.decline],
    data: { page: "consent" },
    on_finish: (data) => {
      const agreed = data.response === 0;
      onAnswer(agreed);
      send({ participant: state.participant, kind: "consent", item: "consent", value: agreed });
    },
  };
}

function trainingTrial(config) {
  // "paired" (the study's): each gait with its label. "labels": the labels alone, so that choosing
  // a gait's label later is not a test of memory for a pairing shown here.
  const paired = (config.training || "paired") === "paired";
  const pages = config.gaits.map(
    (g) =>
      `<p class="gait-label">${escapeHtml(g.label)}</p><p>${escapeHtml(g.meaning)}</p>` +
      `<p><i>Example: "${escapeHtml(g.sentence)}"</i></p>${paired ? media(config, g) : ""}`,
  );
  const intro = paired
    ? "You will now see each way of walking with its label, the label's meaning and an example of its use."
    : "You will now see each label you will use, its meaning and an example of its use.";
  pages.unshift(
    `<h2>Training</h2><p>${intro} The table of labels stays available from the ` +
      '"Label table" link at the top of every page.</p>',
  );
  return { type: jsPsychInstructions, pages, show_clickable_nav: true, data: { page: "training" } };
}

const EXPLAIN =
  '<textarea class="explanation" name="explanation" required ' +
  "oninput=\"this.setCustomValidity(this.value.trim() ? '' : 'Please explain your answer.')\"></textarea>";

function scale(r, name) {
  return Array.from({ length: r.scale }, (_, i) => i + 1)
    .map((v) => `<label><input type="radio" name="${escapeHtml(name)}" value="${v}" required>${v}</label>`)
    .join("");
}

function ends(r) {
  return `<div class="rating-ends"><span>${escapeHtml(r.low)}</span><span>${escapeHtml(r.high)}</span></div>`;
}

// Each design's gait page: its question's HTML and how the form's response becomes the answer.
const PAGES = {
  rating: (config, state, gait) => {
    const r = config.rating;
    return {
      html:
        `<p>${r.prompt.replace("{label}", escapeHtml(gait.label))}</p>` +
        `<div class="rating-scale" data-gait="${escapeHtml(gait.key)}">${scale(r, "rating")}</div>` +
        `${ends(r)}<p>${escapeHtml(r.explain_prompt)}</p>${EXPLAIN}`,
      value: (response) => ({ rating: Number(response.rating), explanation: response.explanation }),
    };
  },
  "all-labels": (config, state, gait) => {
    const r = config.rating;
    const q = config.all_labels;
    const rows = state.label_order
      .map(
        (name) =>
          `<div class="label-row"><span class="row-label">${escapeHtml(name)}</span>` +
          `<div class="rating-scale" data-label="${escapeHtml(name)}">${scale(r, `rating-${name}`)}</div></div>`,
      )
      .join("");
    return {
      html:
        `<p>${escapeHtml(q.prompt)}</p><div class="all-labels" data-gait="${escapeHtml(gait.key)}">` +
        `${rows}</div>${ends(r)}<p>${escapeHtml(q.explain_prompt || "")}</p>${EXPLAIN}`,
      value: (response) => ({
        ratings: Object.fromEntries(state.label_order.map((name) => [name, Number(response[`rating-${name}`])])),
        explanation: response.explanation,
      }),
    };
  },
  "forced-choice": (config, state, gait) => {
    const q = config.forced_choice;
    const meaning = Object.fromEntries(config.gaits.map((g) => [g.label, g.meaning]));
    const options = state.label_order
      .map(
        (name) =>
          `<label class="choice"><input type="radio" name="choice" value="${escapeHtml(name)}" required>` +
          `<b>${escapeHtml(name)}</b> <span class="meaning">${escapeHtml(meaning[name])}</span></label>`,
      )
      .join("");
    return {
      html:
        `<p>${escapeHtml(q.prompt)}</p><div class="choices" data-gait="${escapeHtml(gait.key)}">${options}</div>` +
        `<p>${escapeHtml(q.explain_prompt || "")}</p>${EXPLAIN}`,
      value: (response) => ({ choice: response.choice, explanation: response.explanation }),
    };
  },
};

function gaitTrial(config, state, gait, number) {
  const page = PAGES[config.design || "rating"](config, state, gait);
  return {
    type: jsPsychSurveyHtmlForm,
    preamble: `<p>Gait ${number} of ${config.gaits.length}</p>${media(config, gait)}`,
    html: page.html,
    data: { page: "gait", gait: gait.key },
    on_finish: (data) => {
      send({ participant: state.participant, kind: "rating", item: gait.key, value: page.value(data.response) });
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
  const answered = (kind, item) => (state.answered[kind] || []).includes(item);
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
    if (!answered("rating", key)) out.push(gaitTrial(config, state, gaits[key], i + 1));
    for (const check of config.attention_checks) {
      if (check.after === i + 1 && !answered("check", check.id)) out.push(checkTrial(state, check));
    }
  });
  const open = config.demographics.filter((d) => !answered("demographic", d.id));
  if (open.length) out.push(demographicsTrial(state, open));
  return out;
}

function showMessage(html) {
  document.getElementById("study").innerHTML = `<div class="jspsych-content">${html}</div>`;
}

// Where a Mechanical Turk assignment is to be submitted, or null (not from Mechanical Turk, or
// a turkSubmitTo that is not one of the study's allowed origins: then the code is typed by hand).
function turkSubmitUrl(config, params) {
  const assignment = params.get("assignmentId");
  const to = params.get("turkSubmitTo");
  if (!assignment || assignment === PREVIEW || !to) return null;
  let origin;
  try {
    origin = new URL(to).origin;
  } catch (err) {
    return null;
  }
  const allowed = ((config.mturk || {}).submit_to || []).map((o) => new URL(o).origin);
  return allowed.includes(origin) ? `${origin}/mturk/externalSubmit` : null;
}

function showCode(config, code, params) {
  let html =
    `<p>${escapeHtml(config.completion)}</p>` +
    `<p id="completion-code" class="completion-code">${escapeHtml(code)}</p>`;
  const url = turkSubmitUrl(config, params);
  if (url) {
    // Mechanical Turk takes the assignment as a form POST naming assignmentId (and our fields).
    html +=
      `<form id="mturk-form" method="POST" action="${escapeHtml(url)}">` +
      `<input type="hidden" name="assignmentId" value="${escapeHtml(params.get("assignmentId"))}">` +
      `<input type="hidden" name="completion_code" value="${escapeHtml(code)}">` +
      '<button id="mturk-submit" type="submit" class="jspsych-btn">Submit the HIT</button></form>';
  } else if (params.get("turkSubmitTo")) {
    html += "<p>This link's submit address is not Mechanical Turk's: please enter the code by hand.</p>";
  }
  showMessage(html);
}

function showPreview(config) {
  const text = ((config.mturk || {}).preview || "<h2>{title}</h2><p>Accept the HIT to begin.</p>").replace(
    "{title}",
    escapeHtml(config.title),
  );
  showMessage(`<div id="mturk-preview">${text}</div>`);
}

async function finish(config, state, params) {
  await queue;
  const { status, data } = await api("api/complete", { participant: state.participant });
  if (status === 200) showCode(config, data.completion_code, params);
  else showError(`The study could not be completed: ${data.error}`);
}

async function main() {
  const { data: config } = await api("api/config");
  // A researcher may delete a section from study.json: an absent list is an empty one.
  for (const name of ["tutorial", "quiz", "attention_checks", "demographics"]) config[name] = config[name] || [];
  document.getElementById("study-title").textContent = config.title;
  document.title = config.title;
  const params = new URLSearchParams(window.location.search);
  // Previewing a HIT: describe the task, ask nothing, make no participant.
  if (params.get("assignmentId") === PREVIEW) return showPreview(config);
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
  if (state.completed) return showCode(config, state.completion_code, params);
  const declined = () => showMessage(`<p id="declined">${escapeHtml(config.consent.declined)}</p>`);
  if (config.consent && state.consent === false) return declined();
  let agreed = !config.consent || state.consent === true;
  const rest = timeline(config, state);
  const trials = [];
  if (!agreed) {
    // The rest of the study runs only for someone who agrees.
    trials.push(consentTrial(config, state, (answer) => (agreed = answer)));
    trials.push({ timeline: rest, conditional_function: () => agreed });
  } else {
    trials.push(...rest);
  }
  const end = async () => (agreed ? finish(config, state, params) : (await queue, declined()));
  if (!trials.length) return end(); // everything answered before a restart
  const jsPsych = initJsPsych({ display_element: "study", on_finish: end });
  jsPsych.run(trials);
}

main().catch((err) => showError(`The study could not start: ${err}`));
