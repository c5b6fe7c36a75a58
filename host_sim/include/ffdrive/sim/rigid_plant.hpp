#pragma once
// A rigid plant for fast closed-loop tests: forward dynamics of the controller's own RNEA
// model, q̈ = M(q)⁻¹ (τ − C(q, q̇)q̇ − G(q) − F(q̇)), integrated with RK4 on sub-steps while
// the torque is held for the 1 ms tick (as a drive's current loop would hold it). With the
// same description as the controller it is a "perfect model" plant. Motor-side encoders are
// quantised to their resolution and delivered as wrapping uint32 counters.

#include <Eigen/Cholesky>
#include <array>
#include <cmath>
#include <cstdint>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::sim {

class RigidPlant {
 public:
  explicit RigidPlant(const robot::Description& d, int substeps = 10)
      : desc_(d), model_(robot::make_rnea_model<double>(d)), substeps_(substeps) {}

  void reset(const JointVec<double>& q0, const JointVec<double>& qd0 = JointVec<double>::Zero()) {
    q_ = q0;
    qd_ = qd0;
    brakes_.fill(false);
  }

  // Holding brakes (rigid gears: a braked joint stops dead and stays where it is; the free
  // joints move under the constrained dynamics, q̈_B = 0).
  void set_brakes(const std::array<bool, kNumJoints>& engaged) {
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (engaged[j] && !brakes_[j])
        qd_(static_cast<Eigen::Index>(j)) = 0.0;
    }
    brakes_ = engaged;
  }
  const std::array<bool, kNumJoints>& brakes() const { return brakes_; }

  // Holds the joint torque for one tick of `dt_s`.
  void advance(const JointVec<double>& torque_Nm, double dt_s = kTick_s) {
    const double h = dt_s / substeps_;
    for (int i = 0; i < substeps_; ++i) {
      const JointVec<double> k1v = qd_, k1a = accel(q_, qd_, torque_Nm);
      const JointVec<double> k2v = qd_ + 0.5 * h * k1a,
                             k2a = accel(q_ + 0.5 * h * k1v, k2v, torque_Nm);
      const JointVec<double> k3v = qd_ + 0.5 * h * k2a,
                             k3a = accel(q_ + 0.5 * h * k2v, k3v, torque_Nm);
      const JointVec<double> k4v = qd_ + h * k3a, k4a = accel(q_ + h * k3v, k4v, torque_Nm);
      q_ += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
      qd_ += h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    }
  }

  // Motor-side counters: round(q·N·counts/2π), wrapped to 32 bits like the drive's latch.
  std::array<std::uint32_t, kNumJoints> encoder_raw() const {
    std::array<std::uint32_t, kNumJoints> raw{};
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto& dr = desc_.drives[j];
      const double counts = q_(static_cast<Eigen::Index>(j)) * dr.gear_ratio *
                            dr.encoder_counts_per_rev / (2.0 * 3.14159265358979323846);
      raw[j] = static_cast<std::uint32_t>(static_cast<std::int64_t>(std::llround(counts)));
    }
    return raw;
  }

  const JointVec<double>& q() const { return q_; }
  const JointVec<double>& qd() const { return qd_; }

 private:
  JointVec<double> accel(const JointVec<double>& q, const JointVec<double>& qd,
                         const JointVec<double>& tau) {
    static const JointVec<double> kZero = JointVec<double>::Zero();
    const JointMat<double> m = robot::mass_matrix(model_, data_, q);
    const JointVec<double> h = robot::inverse_dynamics(model_, data_, q, qd, kZero);
    bool any = false;
    for (bool b : brakes_)
      any = any || b;
    if (!any)
      return m.ldlt().solve(tau - h);
    // Braked joints: zero acceleration; the free ones solve their block of M.
    JointMat<double> mf = m;
    JointVec<double> rhs = tau - h;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (!brakes_[j])
        continue;
      const auto i = static_cast<Eigen::Index>(j);
      mf.row(i).setZero();
      mf.col(i).setZero();
      mf(i, i) = 1.0;
      rhs(i) = 0.0;
    }
    return mf.ldlt().solve(rhs);
  }

  robot::Description desc_;
  robot::RneaModel<double> model_;
  robot::RneaData<double> data_;
  int substeps_;
  JointVec<double> q_ = JointVec<double>::Zero();
  JointVec<double> qd_ = JointVec<double>::Zero();
  std::array<bool, kNumJoints> brakes_{};
};

}  // namespace ffdrive::sim
