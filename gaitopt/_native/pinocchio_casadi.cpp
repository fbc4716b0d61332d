// Pinocchio's rigid-body algorithms instantiated on casadi::SX, exposed to Python.
//
// Why this exists: PyPI's `pin` wheels do not ship `pinocchio.casadi`. Pinocchio's algorithms are
// templates on the scalar type, so compiling them once for casadi::SX gives exact symbolic dynamics.
// We keep the Python boundary trivial: a serialized pinocchio::Model comes in (Model::saveToString),
// serialized casadi::Function objects go out (Function::serialize), and the Python side deserializes
// them with the casadi wheel. No casadi or pinocchio C++ type ever crosses into Python.

#include "native.hpp"

#include <casadi/config.h>

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>

namespace py = pybind11;

namespace gaitopt_native
{
  ADModel load_model(const std::string & serialized)
  {
    pinocchio::Model model;
    model.loadFromString(serialized);
    return model.cast<SX>();
  }

  std::string serialize(
    const std::string & name,
    const std::vector<SX> & in,
    const std::vector<std::string> & in_names,
    const std::vector<SX> & out,
    const std::vector<std::string> & out_names)
  {
    return casadi::Function(name, in, out, in_names, out_names).serialize();
  }

  // Whole-model functions: M(q), b(q,v), rnea(q,v,a), aba(q,v,tau), com(q), integrate, difference.
  FunctionMap model_functions(const std::string & serialized)
  {
    ADModel model = load_model(serialized);
    ADData data(model);
    FunctionMap out;
    Symbol q("q", model.nq), v("v", model.nv), a("a", model.nv);
    Symbol q1("q1", model.nq);

    pinocchio::crba(model, data, q.eigen, pinocchio::Convention::LOCAL);
    data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
    out["mass_matrix"] = serialize("mass_matrix", {q.sx}, {"q"}, {to_sx(data.M)}, {"M"});

    ADVector b = pinocchio::nonLinearEffects(model, data, q.eigen, v.eigen);
    out["nonlinear_effects"] =
      serialize("nonlinear_effects", {q.sx, v.sx}, {"q", "v"}, {to_sx(b)}, {"b"});

    ADVector t = pinocchio::rnea(model, data, q.eigen, v.eigen, a.eigen);
    out["rnea"] =
      serialize("rnea", {q.sx, v.sx, a.sx}, {"q", "v", "a"}, {to_sx(t)}, {"tau"});

    add_forward_dynamics(model, out);

    ADModel::Vector3 c = pinocchio::centerOfMass(model, data, q.eigen, false);
    out["com"] = serialize("com", {q.sx}, {"q"}, {to_sx(c)}, {"com"});

    ADVector qn = pinocchio::integrate(model, q.eigen, v.eigen);
    out["integrate"] = serialize("integrate", {q.sx, v.sx}, {"q", "v"}, {to_sx(qn)}, {"q_next"});

    ADVector dq = pinocchio::difference(model, q.eigen, q1.eigen);
    out["difference"] =
      serialize("difference", {q.sx, q1.sx}, {"q0", "q1"}, {to_sx(dq)}, {"v"});
    return out;
  }

  // Functions of one frame: placement (p, R), world-aligned Jacobian, and drift J̇v, the frame's
  // classical acceleration at zero joint acceleration (what a contact constraint J a + J̇ v = 0 needs).
  FunctionMap frame_functions(const std::string & serialized, const std::string & frame)
  {
    ADModel model = load_model(serialized);
    if (!model.existFrame(frame))
      throw std::invalid_argument("unknown frame '" + frame + "'");
    const pinocchio::FrameIndex id = model.getFrameId(frame);
    ADData data(model);
    FunctionMap out;
    Symbol q("q", model.nq), v("v", model.nv);
    const ADVector zero = ADVector::Zero(model.nv);
    const std::string tag = "frame_" + std::to_string(id);

    pinocchio::framesForwardKinematics(model, data, q.eigen);
    const auto & oMf = data.oMf[id];
    out["placement"] = serialize(
      tag + "_placement", {q.sx}, {"q"}, {to_sx(oMf.translation()), to_sx(oMf.rotation())},
      {"p", "R"});

    ADData::Matrix6x J(6, model.nv);
    J.setZero();
    pinocchio::computeFrameJacobian(
      model, data, q.eigen, id, pinocchio::LOCAL_WORLD_ALIGNED, J);
    out["jacobian"] = serialize(tag + "_jacobian", {q.sx}, {"q"}, {to_sx(J)}, {"J"});

    pinocchio::forwardKinematics(model, data, q.eigen, v.eigen, zero);
    const auto acc =
      pinocchio::getFrameClassicalAcceleration(model, data, id, pinocchio::LOCAL_WORLD_ALIGNED);
    out["drift"] = serialize(
      tag + "_drift", {q.sx, v.sx}, {"q", "v"}, {to_sx(acc.toVector())}, {"drift"});
    return out;
  }
} // namespace gaitopt_native

PYBIND11_MODULE(_pinocchio_casadi, m)
{
  m.doc() = "Pinocchio algorithms on casadi::SX; returns serialized casadi Functions.";
  m.def("model_functions", &gaitopt_native::model_functions, py::arg("serialized_model"));
  m.def("frame_functions", &gaitopt_native::frame_functions, py::arg("serialized_model"), py::arg("frame"));
  m.attr("pinocchio_version") = PINOCCHIO_VERSION;
  m.attr("casadi_version") = CASADI_VERSION_STRING;
}
