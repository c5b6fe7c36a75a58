#pragma once
// The feedforward of the tick, evaluated on the reference (q*, q̇*, q̈*), never on the measured
// state (paper eq. 16–17): one RNEA sweep returns every term of eq. 16 apart —
// M(q*)q̈*, C(q*, q̇*)q̇*, G(q*) and F(q̇*) — so the telemetry can show each and the method picks
// which to apply.
// The model is the feedforward's own copy: a payload change rebuilds its link-6 constants in
// place (set_link), between ticks, without allocation.

#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::control {

template <typename S>
class Feedforward {
 public:
  using Model = robot::RneaModel<S>;

  explicit Feedforward(const Model& model) : model_(model) {}

  const Model& model() const { return model_; }
  // One link's inertial constants, converted beforehand (robot::link_constants).
  void set_link(std::size_t link, const robot::LinkConstants<S>& c) {
    robot::set_link(model_, link, c);
  }

  const robot::TorqueTerms<S>& terms(const JointVec<S>& q, const JointVec<S>& qd,
                                     const JointVec<S>& qdd) {
    return robot::inverse_dynamics_terms(model_, data_, q, qd, qdd);
  }

  // G(q) alone (eq. 11): one RNEA pass with the gravity chain only.
  const JointVec<S>& gravity(const JointVec<S>& q) { return robot::gravity(model_, data_, q); }

 private:
  Model model_;
  robot::RneaData<S> data_;
};

}  // namespace ffdrive::control
