// The forward dynamics of the whole model, aba(q, v, tau) (see native.hpp for why apart).

#include "native.hpp"

#include <pinocchio/algorithm/aba.hpp>

namespace gaitopt_native
{
  void add_forward_dynamics(const ADModel & model, FunctionMap & out)
  {
    ADData data(model);
    Symbol q("q", model.nq), v("v", model.nv), tau("tau", model.nv);
    ADVector ddq =
      pinocchio::aba(model, data, q.eigen, v.eigen, tau.eigen, pinocchio::Convention::LOCAL);
    out["aba"] =
      serialize("aba", {q.sx, v.sx, tau.sx}, {"q", "v", "tau"}, {to_sx(ddq)}, {"a"});
  }
} // namespace gaitopt_native
