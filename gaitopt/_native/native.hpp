// What the native module's two translation units share (see pinocchio_casadi.cpp for why the
// module exists).
//
// Why two translation units: the build is front-end bound (Pinocchio's templates instantiated on
// casadi::SX). The articulated-body algorithm alone is about half of it (137 of 250 CPU seconds
// measured), so it compiles in forward_dynamics.cpp beside the rest, on another core.
#pragma once

#include <pinocchio/autodiff/casadi.hpp>

#include <pinocchio/multibody.hpp>

#include <map>
#include <string>
#include <vector>

namespace gaitopt_native
{
  using SX = casadi::SX;
  using ADModel = pinocchio::ModelTpl<SX>;
  using ADData = pinocchio::DataTpl<SX>;
  using ADVector = ADModel::VectorXs;
  using FunctionMap = std::map<std::string, std::string>;

  // A column of fresh casadi symbols, plus the same symbols as an Eigen vector of SX scalars.
  struct Symbol
  {
    SX sx;
    ADVector eigen;
    Symbol(const std::string & name, Eigen::Index n)
    : sx(SX::sym(name, n))
    , eigen(n)
    {
      for (Eigen::Index i = 0; i < n; ++i)
        eigen[i] = sx(i);
    }
  };

  template<typename Derived>
  inline SX to_sx(const Eigen::MatrixBase<Derived> & m)
  {
    SX out;
    pinocchio::casadi::copy(m, out);
    return out;
  }

  // One casadi::Function, serialized (defined in pinocchio_casadi.cpp).
  std::string serialize(
    const std::string & name,
    const std::vector<SX> & in,
    const std::vector<std::string> & in_names,
    const std::vector<SX> & out,
    const std::vector<std::string> & out_names);

  // aba(q, v, tau) into ``out`` (forward_dynamics.cpp).
  void add_forward_dynamics(const ADModel & model, FunctionMap & out);
} // namespace gaitopt_native
