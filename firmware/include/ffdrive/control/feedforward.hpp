#pragma once
// The feedforward of the tick, evaluated on the reference (q*, q̇*, q̈*), never on the measured
// state (paper eq. 16–17): one RNEA sweep returns every term of eq. 16 apart —
// M(q*)q̈*, C(q*, q̇*)q̇*, G(q*) and F(q̇*) — so the telemetry can show each and the method picks
// which to apply.

#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::control {

template <typename S>
class Feedforward {
 public:
  using Model = robot::RneaModel<S>;

  explicit Feedforward(const Model& model) : model_(model) {}

  const robot::TorqueTerms<S>& terms(const JointVec<S>& q, const JointVec<S>& qd,
                                     const JointVec<S>& qdd) {
    return robot::inverse_dynamics_terms(model_, data_, q, qd, qdd);
  }

  // G(q) alone (eq. 11): one RNEA pass with the gravity chain only.
  const JointVec<S>& gravity(const JointVec<S>& q) { return robot::gravity(model_, data_, q); }

 private:
  const Model& model_;
  robot::RneaData<S> data_;
};

}  // namespace ffdrive::control
