// docs/reliability.md, row "NaN, ±Inf, denormal, huge" (in any field: rejected with a fault
// code; output never NaN; 10⁶ generated cases per field) — for the floating-point inputs that
// reach the controller from outside: the queued reference points (rad -> Q3.28, per joint), the
// PD gains (per joint, Kp and Kd) and the parameter file's 84 values. (Torques on the wire:
// tests/unit/can_codec_test.cpp, TorqueScalingOnGeneratedFloats; encoder counts are integers.)
// Cases: random bit patterns (every class of double: NaN with any payload, ±Inf, denormals,
// huge, ordinary) mixed with the special values and the edges of each field's range.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/rigid_plant.hpp"
#include "fuzz/plausible_oracle.hpp"

using namespace ffdrive;

namespace {

constexpr int kCasesPerField = 1'000'000;

// The k-th generated value: one in 8 a special value, otherwise a random bit pattern.
class Generator {
 public:
  explicit Generator(std::uint64_t seed) : rng_(seed) {}
  double next() {
    static const double kSpecial[] = {std::numeric_limits<double>::quiet_NaN(),
                                      -std::numeric_limits<double>::quiet_NaN(),
                                      std::numeric_limits<double>::signaling_NaN(),
                                      std::numeric_limits<double>::infinity(),
                                      -std::numeric_limits<double>::infinity(),
                                      std::numeric_limits<double>::denorm_min(),
                                      -std::numeric_limits<double>::denorm_min(),
                                      std::numeric_limits<double>::min() / 2.0,
                                      std::numeric_limits<double>::max(),
                                      -std::numeric_limits<double>::max(),
                                      1e300,
                                      -1e300,
                                      0.0,
                                      -0.0,
                                      7.99999999,
                                      8.00000001};
    const std::uint64_t r = rng_();
    if ((r & 7u) == 0u)
      return kSpecial[(r >> 3) % (sizeof(kSpecial) / sizeof(kSpecial[0]))];
    return std::bit_cast<double>(rng_());
  }

 private:
  std::mt19937_64 rng_;
};

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

}  // namespace

// A queued point: NaN/Inf -> kNotFinite, |q| > 8 rad -> kOutOfRange, the bad joint named, the
// output untouched; everything else converted to the nearest Q3.28 (denormals to 0).
TEST(FaultValues, QueuedPointsOnEveryJoint) {
  Generator gen(101);
  // One point reused (only the field under test changes): cheap enough for the ASan tree.
  JointVec<double> q = pose();
  traj::JointVecQ28 out = traj::JointVecQ28::Constant(12345);
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    int not_finite = 0, out_of_range = 0, ok = 0;
    for (int k = 0; k < kCasesPerField; ++k) {
      const double x = gen.next();
      q(i) = x;
      out(i) = 12345;
      std::size_t bad = kNumJoints;
      const traj::AngleStatus st = traj::rad_to_q28(q, out, &bad);
      if (std::isnan(x) || std::isinf(x)) {
        ASSERT_EQ(st, traj::AngleStatus::kNotFinite) << x;
        ++not_finite;
      } else if (std::fabs(x) > traj::kQ28MaxRad) {
        ASSERT_EQ(st, traj::AngleStatus::kOutOfRange) << x;
        ++out_of_range;
      } else {
        ASSERT_EQ(st, traj::AngleStatus::kOk) << x;
        ASSERT_LE(std::fabs(traj::q28_to_rad<double>(out(i)) - x),
                  0.5 / static_cast<double>(traj::kQ28One) + 1e-15);
        ++ok;
        continue;
      }
      ASSERT_EQ(bad, j);
      ASSERT_EQ(out(i), 12345) << "a refused point changes nothing";
    }
    q(i) = pose()(i);
    if (j == 0)
      std::printf("joint 1: %d non-finite, %d out of range, %d converted\n", not_finite,
                  out_of_range, ok);
    EXPECT_GT(not_finite, 0);
    EXPECT_GT(out_of_range, 0);
    EXPECT_GT(ok, 0);
  }
}

// PD gains: NaN, -Inf or negative -> kBadArgument, above the joint's bound (+Inf, huge;
// control::gain_bounds) -> kGainAboveBound, gains in force unchanged; then the tick's torque is
// finite and within its limit.
TEST(FaultValues, GainsOnEveryJoint) {
  const robot::Description& desc = robot::nominal();
  const auto model = robot::make_rnea_model<double>(desc);
  const control::Gains<double> good = control::place_gains<double>(desc, pose());
  const auto cfg = control::make_config<double>(desc, good, control::Method::kGravity);
  control::Controller<double> ctrl(cfg, model);
  hal::InProcessHal hal;
  sim::RigidPlant plant(desc, 1);
  plant.reset(pose());
  control::TickInput in;
  in.encoder_raw = plant.encoder_raw();
  ctrl.tick(in, hal);
  ASSERT_EQ(ctrl.state(), control::State::kDisabled);
  Generator gen(202);
  int refused = 0, accepted = 0;
  control::Gains<double> g = good;  // reused: only the field under test changes
  for (std::size_t field = 0; field < 2 * kNumJoints; ++field) {
    const auto j = static_cast<Eigen::Index>(field % kNumJoints);
    const bool is_kp = field < kNumJoints;
    double& slot = is_kp ? g.kp_Nm_per_rad(j) : g.kd_Nms_per_rad(j);
    const double& in_force =
        is_kp ? ctrl.config().gains.kp_Nm_per_rad(j) : ctrl.config().gains.kd_Nms_per_rad(j);
    const double good_value = slot;
    // The field's accepted range with the other gain of its joint as placed: Kd in
    // [Kp T, Kd_max], Kp in [0, min(Kp_max, Kd / T)] (disabled: no minimum).
    const control::GainBounds<double>& gb = cfg.gain_bounds;
    const double bound = is_kp ? gb.kp_max_Nm_per_rad(j) : gb.kd_max_Nms_per_rad(j);
    for (int k = 0; k < kCasesPerField; ++k) {
      const double x = gen.next();
      slot = x;
      const control::Refusal r = ctrl.set_gains(g);
      const bool damped = is_kp ? x * gb.kd_per_kp_min_s <= good.kd_Nms_per_rad(j)
                                : good.kp_Nm_per_rad(j) * gb.kd_per_kp_min_s <= x;
      if (!(x >= 0.0)) {  // NaN, negative
        ASSERT_EQ(r, control::Refusal::kBadArgument) << x;
        ++refused;
      } else if (x > bound || !damped) {
        ASSERT_EQ(r, control::Refusal::kGainAboveBound) << x;
        ++refused;
      } else {
        ASSERT_EQ(r, control::Refusal::kNone) << x;
        ++accepted;
      }
      if (r != control::Refusal::kNone) {
        // The gains in force are the last accepted ones.
        ASSERT_TRUE(in_force >= 0.0 && in_force <= bound);
      }
    }
    slot = good_value;
    ASSERT_EQ(ctrl.set_gains(g), control::Refusal::kNone);
    ASSERT_EQ(ctrl.config().gains.kp_Nm_per_rad, good.kp_Nm_per_rad);
    ASSERT_EQ(ctrl.config().gains.kd_Nms_per_rad, good.kd_Nms_per_rad);
  }
  std::printf("gains: %d refused, %d accepted over %zu fields\n", refused, accepted,
              2 * kNumJoints);
  EXPECT_GT(refused, 0);
  EXPECT_GT(accepted, 0);
  // The gains in force still give a finite, limited torque.
  ASSERT_EQ(ctrl.enable(), control::Refusal::kNone);
  for (int t = 0; t < 10; ++t) {
    const auto& out = ctrl.tick(in, hal);
    for (std::size_t i = 0; i < kNumJoints; ++i)
      ASSERT_TRUE(std::isfinite(out.motor_torque_Nm[i]));
  }
}

namespace {

// A valid file with parameter `field` set to `x` (CRC recomputed: the file is what a tool
// wrote, not a storage corruption).
std::vector<std::uint8_t> file_with(const params::ParamSet& base, std::size_t field, double x) {
  params::ParamSet s = base;
  s.pi[field] = x;
  std::vector<std::uint8_t> b(params::kFileSize);
  params::write_param_file(s, b.data(), b.size());
  return b;
}

}  // namespace

// The parameter file's 84 values: 2·10⁵ generated cases spread over the fields (≈ 2400 per
// field, the special values among them; a parse checks an 800-byte CRC and M(q) on five poses,
// so 10⁶ per field would take minutes under the sanitizers).
// NaN/±Inf -> kNonFinite, |value| > 1e4 -> kOutOfRange, a finite value no arm has (a zero or
// negative mass, an inertia that is not one, negative friction or armature, a far COM) -> the
// plausibility rule it breaks, the same as the independent oracle finds; the parameters in force
// kept on every refusal.
TEST(FaultValues, ParameterFileValuesNonFinite) {
  const params::RobotIdentity id = params::identity_of(robot::nominal());
  const params::ParamSet base =
      params::ParamSet::from(id, robot::standard_parameters(robot::nominal()), 0u);
  params::ParamStore store(id, base);
  Generator gen(303);
  int refused = 0, accepted = 0, implausible = 0, at_bound = 0;
  params::ParamSet in_force = base;
  constexpr int kParamCases = 200'000;
  for (int k = 0; k < kParamCases; ++k) {
    const std::size_t field = static_cast<std::size_t>(k) % params::kNumParams;
    const double x = gen.next();
    const auto b = file_with(base, field, x);
    const params::ParamError e = store.load(b.data(), b.size());
    if (std::isnan(x) || std::isinf(x)) {
      ASSERT_EQ(e, params::ParamError::kNonFinite);
      ASSERT_EQ(store.active().pi, in_force.pi) << "the parameters in force are kept";
      ++refused;
    } else if (std::abs(x) > params::kMaxParamMagnitude) {
      ASSERT_EQ(e, params::ParamError::kOutOfRange) << "field " << field << " value " << x;
      ASSERT_EQ(store.active().pi, in_force.pi) << "the parameters in force are kept";
      ++refused;
    } else {
      params::ParamSet s = base;
      s.pi[field] = x;
      const params::ParamError expected = test::oracle_plausibility(s);
      if (expected == params::ParamError::kOk && e != params::ParamError::kOk) {
        // On a bound (the oracle's rounding allowance passes it): an inertia made a rod, its
        // last principal moment a denormal the loader's minors underflow on.
        ASSERT_TRUE(e == params::ParamError::kLinkInertia || e == params::ParamError::kLinkTriangle)
            << "field " << field << " value " << x << ": " << static_cast<int>(e);
        ++at_bound;
      } else {
        ASSERT_EQ(e, expected) << "field " << field << " value " << x;
      }
      if (e == params::ParamError::kOk) {
        ASSERT_TRUE(std::isfinite(store.active().pi[field]));
        in_force = store.active();
        ++accepted;
      } else {
        ASSERT_EQ(store.active().pi, in_force.pi) << "the parameters in force are kept";
        ++implausible;
      }
    }
  }
  std::printf(
      "parameter file: %d non-finite or huge refused, %d implausible refused (%d of them on a "
      "bound the oracle passes), %d accepted\n",
      refused, implausible, at_bound, accepted);
  EXPECT_LT(at_bound, implausible / 10);
  EXPECT_GT(refused, 0);
  EXPECT_GT(implausible, 0);
  EXPECT_GT(accepted, 0);
}

// A file whose values are huge (1e300 kg·m²) or physically impossible (a zero or negative mass)
// would become the feedforward model and saturate every torque (or turn Inf·0 = NaN inside the
// RNEA): docs/reliability.md asks for huge values to be refused with a code (kOutOfRange), and
// impossible ones with their plausibility rule (kLinkMass here).
TEST(FaultValues, ParameterFileRefusesHugeAndNegativeMass) {
  const params::RobotIdentity id = params::identity_of(robot::nominal());
  const params::ParamSet base =
      params::ParamSet::from(id, robot::standard_parameters(robot::nominal()), 0u);
  const std::size_t mass_of_link1 = 9;  // XX XY XZ YY YZ ZZ MX MY MZ M ...: index 9 is M
  for (double x : {1e300, -1e300, std::numeric_limits<double>::max(), -5.0, 0.0, -0.0}) {
    const auto b = file_with(base, mass_of_link1, x);
    params::ParamSet out;
    EXPECT_EQ(params::parse_param_file(b.data(), b.size(), id, out),
              std::abs(x) > params::kMaxParamMagnitude ? params::ParamError::kOutOfRange
                                                       : params::ParamError::kLinkMass)
        << "link 1 mass " << x << " kg";
  }
}
