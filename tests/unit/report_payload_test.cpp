// report.md (host_sim/src/report.cpp) on synthetic metrics: it says first, in its opening lines,
// when the controller's payload is not the plant's (both values), and its "What differs"
// section names saturation as a cause only for joints that saturated.
#include <gtest/gtest.h>

#include <string>

#include "ffdrive/robot/payload.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/report.hpp"

using namespace ffdrive;

namespace {

sim::MethodMetrics metrics(double err_rad, std::size_t saturated_j2) {
  sim::MethodMetrics m;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    m.max_abs_error_rad[j] = err_rad;
    m.rms_error_rad[j] = 0.5 * err_rad;
    m.response_lag_ms[j] = 5.0;
    m.max_abs_error_after_stop_rad[j] = 0.1 * err_rad;
    m.torque_rms_Nm.command[j] = 10.0;
    m.torque_rms_Nm.gravity[j] = 5.0;
  }
  m.mean_response_lag_ms = 5.0;
  m.saturated_ticks_per_joint[1] = saturated_j2;
  m.saturated_ticks = saturated_j2;
  return m;
}

struct Input {
  robot::Description plant = robot::nominal();
  robot::Payload told = robot::payload_of(robot::nominal());
  sim::ReportInput in;
  Input(double plant_kg, double told_kg, std::size_t saturated_j2) {
    robot::set_payload(plant, sim::payload_from_mass(plant_kg));
    told = sim::payload_from_mass(told_kg);
    // complete 4x worse than gravity on every joint (the empty arm told 3 kg).
    in.methods = {{"gravity", metrics(0.018, saturated_j2)}, {"complete", metrics(0.075, 0)}};
    in.plant = &plant;
    in.controller = &robot::nominal();
    in.controller_payload = &told;
  }
};

std::string opening(const std::string& md) {
  return md.substr(0, md.find("## "));
}

std::string section(const std::string& md, const std::string& title) {
  const auto a = md.find(title);
  const auto b = md.find("\n## ", a + 1);
  return a == std::string::npos ? "" : md.substr(a, b - a);
}

}  // namespace

TEST(Report, OpensWithAPayloadMismatchAndBothValues) {
  Input i(0.0, 3.0, 0);
  const std::string md = sim::report_markdown(i.in);
  const std::string top = opening(md);
  EXPECT_NE(top.find("Payload mismatch: the controller is told 3 kg"), std::string::npos) << top;
  EXPECT_NE(top.find("the plant carries 0 kg"), std::string::npos) << top;
  // Same payload: said plainly, no mismatch.
  Input same(3.0, 3.0, 0);
  const std::string top2 = opening(sim::report_markdown(same.in));
  EXPECT_EQ(top2.find("mismatch"), std::string::npos) << top2;
  EXPECT_NE(top2.find("controller and plant both 3 kg"), std::string::npos) << top2;
  EXPECT_NE(md.find("Payload: plant 0.00 kg, controller 3.00 kg"), std::string::npos);
}

TEST(Report, WhatDiffersBlamesSaturationOnlyWhereItHappened) {
  Input none(0.0, 3.0, 0);
  const std::string why = section(sim::report_markdown(none.in), "## What differs and why");
  ASSERT_FALSE(why.empty());
  EXPECT_NE(why.find("The 40 % error target is missed on J1"), std::string::npos) << why;
  EXPECT_EQ(why.find("saturates the feedforward"), std::string::npos) << why;
  EXPECT_EQ(why.find("The current loops saturated"), std::string::npos) << why;
  EXPECT_NE(why.find("None of these joints saturated"), std::string::npos) << why;
  EXPECT_NE(why.find("The controller's payload (3 kg"), std::string::npos) << why;
  // With saturation on J2 under gravity it is named, and the unsaturated joints are told apart.
  Input sat(3.0, 3.0, 40);
  const std::string why2 = section(sim::report_markdown(sat.in), "## What differs and why");
  EXPECT_NE(why2.find("Where a joint saturates the feedforward is cut off"), std::string::npos)
      << why2;
  EXPECT_NE(why2.find("On the joints that did not saturate"), std::string::npos) << why2;
  EXPECT_EQ(why2.find("payload ("), std::string::npos) << why2;
}
