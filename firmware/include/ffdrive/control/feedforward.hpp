#pragma once
// The feedforward of the tick, evaluated on the reference (q*, q̇*, q̈*), never on the measured
// state (paper eq. 16–17). The tick asks for what its method applies: τ = M q̈ + C q̇ + G + F as
// one RNEA chain (total), or G alone (gravity). The four terms apart (terms) cost three chains:
// logs and telemetry take them outside the tick (Controller::feedforward_terms).
// The model is the feedforward's own copy: a payload change rebuilds its link-6 constants in
// place (set_link), between ticks, without allocation.
//
// Inputs and outputs are SI (rad, rad/s, rad/s², N·m). A scalar whose recursion runs in
// normalised units (Q15.16, robot::ModelUnits) is converted here, the stage boundary: q̇ × T0,
// q̈ × T0² in (both powers of two: shifts), each input limited to the range the fixed-point
// analysis covers (RneaModel::input_limit_qd/qdd; fixed::bounded: limited and counted, never
// silent), torque × 1/τ0 out
// (τ0 = 1 N·m for Q15.16: nothing to do).

#include <type_traits>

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
    if constexpr (kScaled) {
      to_model(qd, qdd);
      return to_si(robot::inverse_dynamics(model_, data_, q, qd_model_, qdd_model_));
    } else {
      return robot::inverse_dynamics(model_, data_, q, qd, qdd);
    }
  }

  // The four terms apart, in the caller's workspace (not the tick's).
  const robot::TorqueTerms<S>& terms(robot::RneaData<S>& ws, const JointVec<S>& q,
                                     const JointVec<S>& qd, const JointVec<S>& qdd) const {
    static_assert(!kScaled || kUnits.torque() == 1.0, "terms: torque unit other than 1 N m");
    if constexpr (kScaled) {
      JointVec<S> qd_m, qdd_m;
      for (Eigen::Index j = 0; j < qd.size(); ++j) {
        qd_m(j) = bound(qd(j) * kVelocityFactor, model_.input_limit_qd(j));
        qdd_m(j) = bound(qdd(j) * kAccelerationFactor, model_.input_limit_qdd(j));
      }
      return robot::inverse_dynamics_terms(model_, ws, q, qd_m, qdd_m);
    } else {
      return robot::inverse_dynamics_terms(model_, ws, q, qd, qdd);
    }
  }

  // G(q) alone (eq. 11): one RNEA pass with the gravity chain only.
  const JointVec<S>& gravity(const JointVec<S>& q) {
    if constexpr (kScaled)
      return to_si(robot::gravity(model_, data_, q));
    else
      return robot::gravity(model_, data_, q);
  }

 private:
  static constexpr robot::ModelUnits kUnits = robot::kModelUnits<S>;
  static constexpr bool kScaled =
      kUnits.length_m != 1.0 || kUnits.time_s != 1.0 || kUnits.mass_kg != 1.0;
  static inline const S kVelocityFactor = S(kUnits.velocity());
  static inline const S kAccelerationFactor = S(kUnits.acceleration());

  static S bound(S x, S limit) {
    if constexpr (std::is_same_v<S, fixed::Q16>)
      return fixed::bounded(x, limit);
    else
      return x;  // a floating-point scalar has no range to leave here
  }

  void to_model(const JointVec<S>& qd, const JointVec<S>& qdd) {
    for (Eigen::Index j = 0; j < qd.size(); ++j) {
      qd_model_(j) = bound(qd(j) * kVelocityFactor, model_.input_limit_qd(j));
      qdd_model_(j) = bound(qdd(j) * kAccelerationFactor, model_.input_limit_qdd(j));
    }
  }
  const JointVec<S>& to_si(const JointVec<S>& tau) {
    if constexpr (kUnits.torque() == 1.0) {
      return tau;
    } else {
      tau_si_ = tau * S(1.0 / kUnits.torque());
      return tau_si_;
    }
  }

  JointVec<S> qd_model_ = JointVec<S>::Zero();
  JointVec<S> qdd_model_ = JointVec<S>::Zero();
  JointVec<S> tau_si_ = JointVec<S>::Zero();

  Model model_;
  robot::RneaData<S> data_;
};

}  // namespace ffdrive::control
