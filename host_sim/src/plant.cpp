// The Simbody plant (host only). Model and assumptions: docs/plant.md.
#include "ffdrive/sim/plant.hpp"

#include <Simbody.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "ffdrive/robot/payload.hpp"

namespace ffdrive::sim {

namespace {

constexpr double kTwoPi = 6.283185307179586476925;

Eigen::Index ix(std::size_t j) {
  return static_cast<Eigen::Index>(j);
}

// Uniform in [-1, 1) from the standardised 64-bit Mersenne Twister (same numbers everywhere).
double uniform_pm1(std::mt19937_64& gen) {
  return static_cast<double>(gen() >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

// Box-Muller on the same generator: deterministic, unlike std::normal_distribution's
// implementation-defined algorithm.
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : gen_(seed) {}
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = 0.0;
    do {
      u1 = static_cast<double>(gen_() >> 11) / 9007199254740992.0;
    } while (u1 <= 0.0);
    const double u2 = static_cast<double>(gen_() >> 11) / 9007199254740992.0;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(kTwoPi * u2);
    has_spare_ = true;
    return r * std::cos(kTwoPi * u2);
  }

 private:
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

SimTK::Vec3 to_simtk(const Vec3<double>& v) {
  return SimTK::Vec3(v(0), v(1), v(2));
}
Vec3<double> from_simtk(const SimTK::Vec3& v) {
  return Vec3<double>(v[0], v[1], v[2]);
}

SimTK::MassProperties mass_properties(const robot::LinkInertial& l) {
  const Mat3<double>& c = l.inertia_com_kgm2;
  const SimTK::Inertia i_com(SimTK::Vec3(c(0, 0), c(1, 1), c(2, 2)),
                             SimTK::Vec3(c(0, 1), c(0, 2), c(1, 2)));
  // Simbody wants the inertia about the body origin.
  return SimTK::MassProperties(l.mass_kg, to_simtk(l.com_m),
                               i_com.shiftFromMassCenter(-to_simtk(l.com_m), l.mass_kg));
}

// First-order current loop (motor side): tau(t) = c + (tau0 - c) exp(-(t - t0)/T_c). The
// command is held between calls, so this closed form is exact and adds no stiff state.
struct CurrentLoop {
  double t0_s = 0.0;
  JointVec<double> tau0_Nm = JointVec<double>::Zero();
  JointVec<double> command_Nm = JointVec<double>::Zero();  // after saturation
  JointVec<double> time_constant_s = JointVec<double>::Ones();
  double at(std::size_t j, double t_s) const {
    const double c = command_Nm(ix(j));
    return c + (tau0_Nm(ix(j)) - c) * std::exp(-(t_s - t0_s) / time_constant_s(ix(j)));
  }
};

struct JointParams {
  double n = 1.0;             // gear ratio
  double k = 0.0, c = 0.0;    // gear stiffness and damping, output side
  double fc = 0.0, fv = 0.0;  // Coulomb, viscous
  double fs = 0.0, vs = 1.0;  // Stribeck excess and velocity
  double eps = 1.0;           // smooth-sign width
};

// Gear spring-damper between rotor and link, motor torque and friction on the rotor.
// Coordinates are in joint units: the rotor's angle is motor angle / N and its inertia N²·J_m
// (Spong's elastic-joint model; the rotor's gyroscopic coupling to the carrier link is
// neglected, an O(1/N) effect).
class DriveForces : public SimTK::Force::Custom::Implementation {
 public:
  DriveForces(std::array<SimTK::MobilizedBody, kNumJoints> links,
              std::array<SimTK::MobilizedBody, kNumJoints> rotors,
              std::array<JointParams, kNumJoints> params, const CurrentLoop* loop, bool friction)
      : links_(links), rotors_(rotors), p_(params), loop_(loop), friction_(friction) {}

  double friction_Nm(std::size_t j, double w) const {
    if (!friction_) {
      return 0.0;
    }
    const JointParams& p = p_[j];
    const double stribeck = p.fs * std::exp(-(w / p.vs) * (w / p.vs));
    return (p.fc + stribeck) * std::tanh(w / p.eps) + p.fv * w;
  }

  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>&,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector& mobility) const override {
    const double t = s.getTime();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double q = links_[j].getOneQ(s, SimTK::MobilizerQIndex(0));
      const double u = links_[j].getOneU(s, SimTK::MobilizerUIndex(0));
      const double th = rotors_[j].getOneQ(s, SimTK::MobilizerQIndex(0));
      const double w = rotors_[j].getOneU(s, SimTK::MobilizerUIndex(0));
      const JointParams& p = p_[j];
      const double tau_gear = p.k * (th - q) + p.c * (w - u);
      const double tau_motor = p.n * loop_->at(j, t);
      links_[j].applyOneMobilityForce(s, SimTK::MobilizerUIndex(0), tau_gear, mobility);
      rotors_[j].applyOneMobilityForce(s, SimTK::MobilizerUIndex(0),
                                       tau_motor - tau_gear - friction_Nm(j, w), mobility);
    }
  }

  SimTK::Real calcPotentialEnergy(const SimTK::State& s) const override {
    double e = 0.0;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double d = rotors_[j].getOneQ(s, SimTK::MobilizerQIndex(0)) -
                       links_[j].getOneQ(s, SimTK::MobilizerQIndex(0));
      e += 0.5 * p_[j].k * d * d;
    }
    return e;
  }

 private:
  std::array<SimTK::MobilizedBody, kNumJoints> links_;
  std::array<SimTK::MobilizedBody, kNumJoints> rotors_;
  std::array<JointParams, kNumJoints> p_;
  const CurrentLoop* loop_;
  bool friction_;
};

}  // namespace

robot::Description perturbed_description(const robot::Description& nominal,
                                         const PlantConfig& config) {
  robot::Description d = nominal;
  // The true payload: the nominal one's shape at config.payload_kg (inertia scaled with the
  // mass, so 0 kg is no payload at all).
  robot::set_payload(d, robot::scaled_payload(nominal, config.payload_kg));
  if (!config.perturb) {
    return d;
  }
  std::mt19937_64 gen(config.seed);
  const Tolerances& t = config.tolerances;
  auto scale = [&gen](double frac) { return 1.0 + frac * uniform_pm1(gen); };
  for (auto& l : d.links) {
    l.mass_kg *= scale(t.mass_frac);
    for (int k = 0; k < 3; ++k) {
      l.com_m(k) += t.com_m * uniform_pm1(gen);
    }
    // One factor for the whole tensor keeps it a physical inertia (triangle inequalities).
    l.inertia_com_kgm2 *= scale(t.inertia_frac);
  }
  for (auto& dr : d.drives) {
    dr.rotor_inertia_kgm2 *= scale(t.rotor_inertia_frac);
    dr.coulomb_Nm *= scale(t.friction_frac);
    dr.viscous_Nms_per_rad *= scale(t.friction_frac);
    dr.stribeck_Nm *= scale(t.friction_frac);
    dr.gear_stiffness_Nm_per_rad *= scale(t.stiffness_frac);
    dr.gear_damping_Nms_per_rad *= scale(t.stiffness_frac);
  }
  return d;
}

struct Plant::Impl {
  PlantConfig config;
  robot::Description truth;
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  SimTK::Force::Gravity gravity;
  SimTK::MobilizedBody base;
  std::array<SimTK::MobilizedBody, kNumJoints> links;
  std::array<SimTK::MobilizedBody, kNumJoints> rotors;
  std::array<JointParams, kNumJoints> params{};
  CurrentLoop loop;
  std::unique_ptr<SimTK::RungeKuttaMersonIntegrator> integ;
  SimTK::State state;
  PlantSensors sensors;
  JointVec<double> holding_Nm = JointVec<double>::Zero();
  std::array<std::uint64_t, kNumJoints> saturated_ticks{};
  std::uint64_t saturated_any = 0;
  std::array<bool, kNumJoints> brakes{};  // holding brakes engaged (rotor locked)
  Gaussian noise;
  Vec3<double> g_m_s2 = Vec3<double>::Zero();

  Impl(const PlantConfig& c, const robot::Description& nominal)
      : config(c),
        truth(perturbed_description(nominal, c)),
        gravity(forces, matter, SimTK::UnitVec3(-SimTK::ZAxis), 0.0),
        noise(c.seed ^ 0x9E3779B97F4A7C15ULL) {
    build();
  }

  void build() {
    if (config.gravity) {
      g_m_s2 = truth.gravity_m_s2;
      gravity.setDefaultGravityVector(to_simtk(g_m_s2));
    }
    // Base: a pedestal on a 6-axis spring-damper (Bushing: x-y-z rotations, then translations,
    // qdot = u) or welded to the floor.
    const BaseMount& bm = config.base;
    const SimTK::Inertia base_i_com(to_simtk(bm.inertia_kgm2));
    const SimTK::Body::Rigid base_body(
        SimTK::MassProperties(bm.mass_kg, to_simtk(bm.com_m),
                              base_i_com.shiftFromMassCenter(-to_simtk(bm.com_m), bm.mass_kg)));
    if (config.compliant_base) {
      SimTK::MobilizedBody::Bushing b(matter.Ground(), SimTK::Transform(), base_body,
                                      SimTK::Transform());
      for (int k = 0; k < 6; ++k) {
        const bool rot = k < 3;
        SimTK::Force::MobilityLinearSpring(forces, b, SimTK::MobilizerQIndex(k),
                                           rot ? bm.stiffness_Nm_per_rad : bm.stiffness_N_per_m,
                                           0.0);
        if (config.base_damping) {
          SimTK::Force::MobilityLinearDamper(forces, b, SimTK::MobilizerUIndex(k),
                                             rot ? bm.damping_Nms_per_rad : bm.damping_Ns_per_m);
        }
      }
      base = b;
    } else {
      base = SimTK::MobilizedBody::Weld(matter.Ground(), SimTK::Transform(), base_body,
                                        SimTK::Transform());
    }
    // Links: Craig's modified DH. Frame F on the parent = RotX(alpha) TransX(a) RotZ(offset);
    // the pin turns q about z_F; the link frame is TransZ(d) further along z.
    SimTK::MobilizedBody parent = base;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const robot::DhRow& r = truth.dh[j];
      SimTK::Transform x_pf(SimTK::Rotation(r.alpha_rad, SimTK::XAxis),
                            SimTK::Vec3(r.a_m, 0.0, 0.0));
      x_pf = x_pf * SimTK::Transform(SimTK::Rotation(r.offset_rad, SimTK::ZAxis));
      if (j == 0) {
        x_pf = SimTK::Transform(SimTK::Vec3(0.0, 0.0, truth.shoulder_height_m)) * x_pf;
      }
      const robot::LinkInertial li =
          j + 1 == kNumJoints ? robot::link6_with_payload(truth) : truth.links[j];
      const SimTK::Body::Rigid body(mass_properties(li));
      links[j] = SimTK::MobilizedBody::Pin(parent, x_pf, body,
                                           SimTK::Transform(SimTK::Vec3(0.0, 0.0, -r.d_m)));
      parent = links[j];

      const robot::Drive& dr = truth.drives[j];
      const double j_r = dr.armature_kgm2();
      // A disc: axial inertia N²·J_m, on a ground pin (only its axial inertia matters there).
      const SimTK::Body::Rigid rotor(
          SimTK::MassProperties(0.01, SimTK::Vec3(0), SimTK::Inertia(0.5 * j_r, 0.5 * j_r, j_r)));
      rotors[j] =
          SimTK::MobilizedBody::Pin(matter.Ground(), SimTK::Transform(), rotor, SimTK::Transform());

      JointParams& p = params[j];
      p.n = dr.gear_ratio;
      p.k = dr.gear_stiffness_Nm_per_rad;
      p.c = config.gear_damping ? dr.gear_damping_Nms_per_rad : 0.0;
      p.fc = dr.coulomb_Nm;
      p.fv = dr.viscous_Nms_per_rad;
      p.fs = dr.stribeck_Nm;
      p.vs = dr.stribeck_velocity_rad_s;
      p.eps = dr.sign_smoothing_rad_s;
      loop.time_constant_s(ix(j)) = 1.0 / (kTwoPi * dr.current_loop_bandwidth_Hz);
    }
    SimTK::Force::Custom(forces, new DriveForces(links, rotors, params, &loop, config.friction));
    system.realizeTopology();
  }

  double motor_torque_now(std::size_t j) const { return loop.at(j, state.getTime()); }

  void update_sensors() {
    system.realize(state, SimTK::Stage::Acceleration);
    PlantSensors& s = sensors;
    s.time_s = state.getTime();
    const double tool_m = truth.tool_m;
    const SimTK::MobilizedBody& l6 = links[kNumJoints - 1];
    const SimTK::Vec3 a_tool = l6.findStationAccelerationInGround(state, SimTK::Vec3(0, 0, tool_m));
    const SimTK::Rotation& r6 = l6.getBodyRotation(state);
    const SimTK::Vec3 g = to_simtk(g_m_s2);
    s.tool_gravity_m_s2 = from_simtk(~r6 * g);
    s.tool_accel_m_s2 = from_simtk(~r6 * (a_tool - g));
    const SimTK::Vec3 a_base =
        base.findStationAccelerationInGround(state, to_simtk(config.base.accel_position_m));
    const SimTK::Vec3 axis_g = base.getBodyRotation(state) * to_simtk(config.base.accel_axis);
    s.base_accel_m_s2 = SimTK::dot(axis_g, a_base - g);
    if (config.sensor_noise) {
      for (int k = 0; k < 3; ++k) {
        s.tool_accel_m_s2(k) += config.tool_accel_noise_m_s2 * noise.next();
      }
      s.base_accel_m_s2 += config.base_accel_noise_m_s2 * noise.next();
    }
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double q = links[j].getOneQ(state, SimTK::MobilizerQIndex(0));
      const double th = rotors[j].getOneQ(state, SimTK::MobilizerQIndex(0));
      s.q_link_true_rad(ix(j)) = q;
      s.qd_link_true_rad_s(ix(j)) = links[j].getOneU(state, SimTK::MobilizerUIndex(0));
      s.q_motor_true_rad(ix(j)) = th;
      s.motor_torque_actual_Nm(ix(j)) = motor_torque_now(j);
      // Quantized motor angle: whole counts (floor, as a counter does), wrapped modulo 2^32.
      const double counts_per_rad =
          params[j].n * static_cast<double>(truth.drives[j].encoder_counts_per_rev) / kTwoPi;
      const auto counts = static_cast<std::int64_t>(std::floor(th * counts_per_rad));
      s.encoder_raw[j] = static_cast<std::uint32_t>(
          static_cast<std::uint64_t>(config.encoder_zero_counts[j] + counts));
    }
  }

  void reset(const JointVec<double>& q0) {
    state = system.getDefaultState();
    brakes.fill(false);
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      rotors[j].setOneQ(state, SimTK::MobilizerQIndex(0), q0(ix(j)));
      links[j].setOneQ(state, SimTK::MobilizerQIndex(0), q0(ix(j)));
    }
    state.setTime(0.0);
    state.updU() = 0.0;
    // Fixed point: the springs carry exactly the gravity load at the sagged pose. Converges
    // fast: gravity's position dependence is ~1/100 of the gear and mount stiffness.
    SimTK::Vector residual;
    const SimTK::Vector zero_u(state.getNU(), 0.0);
    for (int it = 0; it < 50; ++it) {
      system.realize(state, SimTK::Stage::Dynamics);
      matter.calcResidualForceIgnoringConstraints(state, zero_u, gravity.getBodyForces(state),
                                                  zero_u, residual);
      double change = 0.0;
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        const double tau = residual[links[j].getFirstUIndex(state)];
        // A locked link is held by its lock, not by the gear.
        holding_Nm(ix(j)) = config.lock_link[j] ? 0.0 : tau / params[j].n;
        const double q = q0(ix(j)) - (config.lock_link[j] ? 0.0 : tau / params[j].k);
        change = std::max(change, std::abs(q - links[j].getOneQ(state, SimTK::MobilizerQIndex(0))));
        links[j].setOneQ(state, SimTK::MobilizerQIndex(0), q);
      }
      if (config.compliant_base) {
        const int u0 = base.getFirstUIndex(state);
        for (int k = 0; k < 6; ++k) {
          const double kk =
              k < 3 ? config.base.stiffness_Nm_per_rad : config.base.stiffness_N_per_m;
          const double x = -residual[u0 + k] / kk;
          change = std::max(change, std::abs(x - base.getOneQ(state, SimTK::MobilizerQIndex(k))));
          base.setOneQ(state, SimTK::MobilizerQIndex(k), x);
        }
      }
      if (change < 1e-15) {
        break;
      }
    }
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (config.lock_link[j]) {
        links[j].lock(state, SimTK::Motion::Position);
      }
      if (config.lock_rotor[j]) {
        rotors[j].lock(state, SimTK::Motion::Position);
      }
    }
    loop.t0_s = 0.0;
    loop.tau0_Nm = holding_Nm;
    loop.command_Nm = holding_Nm;
    saturated_ticks.fill(0);
    saturated_any = 0;
    sensors.saturated.fill(false);
    integ = std::make_unique<SimTK::RungeKuttaMersonIntegrator>(system);
    integ->setAccuracy(config.integrator_accuracy);
    integ->setMaximumStepSize(config.max_step_s);
    integ->setAllowInterpolation(false);
    integ->setReturnEveryInternalStep(false);
    integ->initialize(state);
    state = integ->getState();
    update_sensors();
  }
};

Plant::Plant(const PlantConfig& config, const robot::Description& nominal)
    : impl_(std::make_unique<Impl>(config, nominal)) {
  reset(JointVec<double>::Zero());
}

Plant::~Plant() = default;

void Plant::reset(const JointVec<double>& q0_motor_rad) {
  impl_->reset(q0_motor_rad);
}

void Plant::set_motor_torque_command(const JointVec<double>& motor_torque_Nm) {
  Impl& m = *impl_;
  const double t = m.state.getTime();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const double peak = m.truth.drives[j].motor_peak_torque_Nm;
    double c = motor_torque_Nm(ix(j));
    if (!std::isfinite(c)) {
      c = 0.0;  // a drive rejects a non-finite setpoint; counted as saturated below
      m.sensors.saturated[j] = true;
    } else {
      m.sensors.saturated[j] = std::abs(c) > peak;
    }
    m.loop.tau0_Nm(ix(j)) = m.loop.at(j, t);
    m.loop.command_Nm(ix(j)) = std::clamp(c, -peak, peak);
  }
  m.loop.t0_s = t;
  // The forces changed outside the State: drop cached derivatives before the next step.
  m.integ->updAdvancedState().invalidateAllCacheAtOrAbove(SimTK::Stage::Dynamics);
  m.integ->reinitialize(SimTK::Stage::Dynamics, false);
}

// A holding brake acts on the motor shaft: engaged, the rotor is locked where it is (Simbody
// lock at position level: q kept, u set to zero) and the link hangs on the gear spring.
void Plant::set_brakes(const std::array<bool, kNumJoints>& engaged) {
  Impl& m = *impl_;
  bool changed = false;
  SimTK::State& s = m.integ->updAdvancedState();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (engaged[j] == m.brakes[j] || m.config.lock_rotor[j])
      continue;
    if (engaged[j])
      m.rotors[j].lock(s, SimTK::Motion::Position);
    else
      m.rotors[j].unlock(s);
    m.brakes[j] = engaged[j];
    changed = true;
  }
  if (!changed)
    return;
  // The lock changed the instance of the system: the integrator restarts from here.
  m.integ->reinitialize(SimTK::Stage::Instance, false);
  m.state = m.integ->getState();
}

const std::array<bool, kNumJoints>& Plant::brakes() const {
  return impl_->brakes;
}

void Plant::advance_1ms() {
  advance(kTick_s);
}

void Plant::advance(double dt_s) {
  Impl& m = *impl_;
  bool any = false;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (m.sensors.saturated[j]) {
      ++m.saturated_ticks[j];
      any = true;
    }
  }
  m.saturated_any += any ? 1U : 0U;
  const double t_end = m.state.getTime() + dt_s;
  while (m.integ->getTime() < t_end) {
    m.integ->stepTo(t_end, t_end);
  }
  m.state = m.integ->getState();
  m.update_sensors();
}

const PlantSensors& Plant::sensors() const {
  return impl_->sensors;
}
const robot::Description& Plant::true_description() const {
  return impl_->truth;
}
const PlantConfig& Plant::config() const {
  return impl_->config;
}
JointVec<double> Plant::holding_motor_torque_Nm() const {
  return impl_->holding_Nm;
}
const std::array<std::uint64_t, kNumJoints>& Plant::saturated_ticks() const {
  return impl_->saturated_ticks;
}
std::uint64_t Plant::saturated_ticks_any() const {
  return impl_->saturated_any;
}

double Plant::counts_per_joint_rev(std::size_t joint) const {
  const robot::Drive& d = impl_->truth.drives[joint];
  return static_cast<double>(d.encoder_counts_per_rev) * d.gear_ratio;
}

double Plant::total_energy_J() const {
  impl_->system.realize(impl_->state, SimTK::Stage::Dynamics);
  return impl_->system.calcEnergy(impl_->state);
}

}  // namespace ffdrive::sim
