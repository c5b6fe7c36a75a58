#pragma once
// The feedforward of the tick, evaluated on the reference (q*, q̇*, q̈*), never on the measured
// state (paper eq. 16–17). The tick asks for what its method applies: τ = M q̈ + C q̇ + G + F as
// one RNEA chain (total), or G alone (gravity). The four terms apart (terms) cost three chains:
// logs and telemetry take them outside the tick (Controller::feedforward_terms).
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

  // M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) (eq. 16): one RNEA chain.
  const JointVec<S>& total(const JointVec<S>& q, const JointVec<S>& qd, const JointVec<S>& qdd) {
    return robot::inverse_dynamics(model_, data_, q, qd, qdd);
  }

  // The four terms apart, in the caller's workspace (not the tick's).
  const robot::TorqueTerms<S>& terms(robot::RneaData<S>& ws, const JointVec<S>& q,
                                     const JointVec<S>& qd, const JointVec<S>& qdd) const {
    return robot::inverse_dynamics_terms(model_, ws, q, qd, qdd);
  }

  // G(q) alone (eq. 11): one RNEA pass with the gravity chain only.
  const JointVec<S>& gravity(const JointVec<S>& q) { return robot::gravity(model_, data_, q); }

 private:
  Model model_;
  robot::RneaData<S> data_;
};

}  // namespace ffdrive::control
