// KDL baseline: the arm as a KDL chain, inverse dynamics by ChainIdSolver_RNE.
#include <kdl/chain.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>

#include "baselines.hpp"

namespace ffdrive::bench {

namespace {

// Craig's modified DH row i is RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i),
// but a KDL segment turns its joint first and then applies its tip frame. So segment i is: a
// RotZ(q_i) joint at its root and, at q = 0 (what KDL's Segment constructor takes),
// tip = RotZ(offset_i) TransZ(d_i) * [RotX(alpha_i) TransX(a_i)], the bracket taken from row
// i+1 (identity after the last joint). The tip frame is then link frame i followed by that
// x-part, and the link's inertia is re-expressed there. Row 1's x-part (frame 0 -> root of
// segment 1) needs a fixed segment in front unless it is the identity.
KDL::Frame x_part(const robot::DhRow& r) {
  return KDL::Frame::DH_Craig1989(r.a_m, r.alpha_rad, 0.0, 0.0);
}

KDL::Chain make_chain(const robot::Description& d) {
  KDL::Chain chain;
  const KDL::Frame first = x_part(d.dh[0]);
  if (!KDL::Equal(first, KDL::Frame::Identity(), 1e-15)) {
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::Fixed), first));
  }
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const robot::DhRow& r = d.dh[i];
    const KDL::Frame next = i + 1 < kNumJoints ? x_part(d.dh[i + 1]) : KDL::Frame::Identity();
    const KDL::Frame tip = KDL::Frame::DH_Craig1989(0.0, 0.0, r.d_m, r.offset_rad) * next;
    const robot::LinkInertial l = i + 1 == kNumJoints ? robot::link6_with_payload(d) : d.links[i];
    const Mat3<double>& ic = l.inertia_com_kgm2;
    const KDL::RigidBodyInertia in_link(
        l.mass_kg, KDL::Vector(l.com_m.x(), l.com_m.y(), l.com_m.z()),
        KDL::RotationalInertia(ic(0, 0), ic(1, 1), ic(2, 2), ic(0, 1), ic(0, 2), ic(1, 2)));
    // I_tip = T_tip_link * I_link, T_tip_link = next^-1.
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotZ), tip, next.Inverse() * in_link));
  }
  return chain;
}

}  // namespace

struct KdlInverseDynamics::Impl {
  KDL::Chain chain;
  KDL::ChainIdSolver_RNE solver;
  KDL::JntArray q, qd, qdd, tau;
  KDL::Wrenches f_ext;

  Impl(const robot::Description& d, const KDL::Chain& c)
      : chain(c),
        solver(chain, KDL::Vector(d.gravity_m_s2.x(), d.gravity_m_s2.y(), d.gravity_m_s2.z())),
        q(kNumJoints),
        qd(kNumJoints),
        qdd(kNumJoints),
        tau(kNumJoints),
        f_ext(chain.getNrOfSegments(), KDL::Wrench::Zero()) {}
};

KdlInverseDynamics::KdlInverseDynamics(const robot::Description& d)
    : impl_(std::make_unique<Impl>(d, make_chain(d))) {}

KdlInverseDynamics::~KdlInverseDynamics() = default;

const JointVec<double>& KdlInverseDynamics::inverse_dynamics(const JointVec<double>& q,
                                                             const JointVec<double>& qd,
                                                             const JointVec<double>& qdd) {
  Impl& m = *impl_;
  m.q.data = q;
  m.qd.data = qd;
  m.qdd.data = qdd;
  m.solver.CartToJnt(m.q, m.qd, m.qdd, m.f_ext, m.tau);
  tau_ = m.tau.data;
  return tau_;
}

}  // namespace ffdrive::bench
