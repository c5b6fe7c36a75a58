// candump log decoder: frames by name and field through the core codec (host only).
#include "ffdrive/sim/can_decode.hpp"

#include <cstdlib>
#include <cstring>
#include <fstream>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/config.hpp"

namespace ffdrive::sim {

namespace {

int hex_digit(char c) {
  if (c >= '0' && c <= '9')
    return c - '0';
  if (c >= 'a' && c <= 'f')
    return c - 'a' + 10;
  if (c >= 'A' && c <= 'F')
    return c - 'A' + 10;
  return -1;
}

std::string fmt(const char* f, auto... v) {
  char buf[160];
  std::snprintf(buf, sizeof buf, f, v...);
  return buf;
}

const char* state_name(std::uint8_t s) {
  return s <= can::kMaxStateCode ? control::to_string(static_cast<control::State>(s)) : "?";
}

const char* command_name(std::uint8_t c) {
  switch (c) {
    case 1:
      return "enable";
    case 2:
      return "disable";
    case 3:
      return "start";
    case 4:
      return "stop";
    case 5:
      return "set-method";
    case 6:
      return "clear-fault";
    case 7:
      return "status-request";
    default:
      return "?";
  }
}

std::string refused(const can::Frame& f, can::Reject r) {
  return fmt("REFUSED (%s) id 0x%03X len %u %s", can::to_string(r), f.id,
             static_cast<unsigned>(f.len), f.fd ? "FD" : "classic");
}

}  // namespace

bool parse_candump_line(const std::string& line, double& time_s, std::string& ifname,
                        can::Frame& frame) {
  // (seconds.micros) ifname ID#DATA | ID##FDATA
  if (line.size() < 5 || line[0] != '(')
    return false;
  const std::size_t close = line.find(')');
  if (close == std::string::npos)
    return false;
  char* end = nullptr;
  time_s = std::strtod(line.c_str() + 1, &end);
  if (end != line.c_str() + close)
    return false;
  std::size_t p = close + 1;
  while (p < line.size() && line[p] == ' ')
    ++p;
  const std::size_t sp = line.find(' ', p);
  if (sp == std::string::npos)
    return false;
  ifname = line.substr(p, sp - p);
  std::string f = line.substr(sp + 1);
  while (!f.empty() && (f.back() == '\n' || f.back() == '\r' || f.back() == ' '))
    f.pop_back();
  const std::size_t hash = f.find('#');
  if (hash == std::string::npos || hash == 0 || hash > 8)
    return false;
  std::uint32_t id = 0;
  for (std::size_t i = 0; i < hash; ++i) {
    const int d = hex_digit(f[i]);
    if (d < 0)
      return false;
    id = id * 16u + static_cast<std::uint32_t>(d);
  }
  if (hash == 8)
    id |= 0x80000000u;  // extended or error frame: never one of ours
  frame = can::Frame{};
  frame.id = id;
  std::size_t q = hash + 1;
  if (q < f.size() && f[q] == '#') {
    frame.fd = true;
    q += 2;  // '#' and the flags nibble
    if (q > f.size())
      return false;
  } else if (q < f.size() && (f[q] == 'R' || f[q] == 'r')) {
    frame.id |= 0x40000000u;  // remote frame
    return true;
  }
  std::size_t n = 0;
  for (; q + 1 < f.size() + 1 && q < f.size(); q += 2) {
    const int hi = hex_digit(f[q]);
    const int lo = q + 1 < f.size() ? hex_digit(f[q + 1]) : -1;
    if (hi < 0 || lo < 0 || n >= 64)
      return false;
    frame.data[n++] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  frame.len = static_cast<std::uint8_t>(n);
  return true;
}

namespace {

// linux/can.h and linux/can/error.h values, spelt out so the decoder reads logs anywhere.
constexpr std::uint32_t kCanErrFlag = 0x20000000u;
constexpr std::uint32_t kCanErrMask = 0x1FFFFFFFu;

std::string describe_error_frame(const can::Frame& f) {
  struct Name {
    std::uint32_t bit;
    const char* name;
  };
  static constexpr Name kClasses[] = {
      {0x001, "tx-timeout"},     {0x002, "lost-arbitration"}, {0x004, "controller"},
      {0x008, "protocol"},       {0x010, "transceiver"},      {0x020, "no-ack"},
      {0x040, "bus-off"},        {0x080, "bus-error"},        {0x100, "restarted"},
      {0x200, "error-counters"},
  };
  static constexpr Name kCrtl[] = {
      {0x01, "rx-overflow"}, {0x02, "tx-overflow"}, {0x04, "rx-warning"}, {0x08, "tx-warning"},
      {0x10, "rx-passive"},  {0x20, "tx-passive"},  {0x40, "active"},
  };
  const std::uint32_t cls = f.id & kCanErrMask;
  std::string s = fmt("CAN error frame class=0x%03X", cls);
  for (const Name& n : kClasses) {
    if ((cls & n.bit) != 0u)
      s += std::string(" ") + n.name;
  }
  if ((cls & 0x004u) != 0u && f.len > 1) {
    s += " crtl=";
    bool any = false;
    for (const Name& n : kCrtl) {
      if ((f.data[1] & n.bit) != 0u) {
        s += std::string(any ? "," : "") + n.name;
        any = true;
      }
    }
    if (!any)
      s += "unspecified";
  }
  s += " data=";
  for (std::size_t i = 0; i < f.len && i < 8; ++i)
    s += fmt("%02X", f.data[i]);
  return s;
}

}  // namespace

std::string describe_frame(const can::Frame& f) {
  using can::Reject;
  // An error frame (8-digit id with CAN_ERR_FLAG; the parser marks 8-digit ids with bit 31).
  if ((f.id & 0x80000000u) != 0u && (f.id & kCanErrFlag) != 0u)
    return describe_error_frame(f);
  switch (f.id) {
    case can::kNmtId: {
      can::Nmt m;
      const Reject r = can::decode(f, m);
      return r != Reject::kNone ? refused(f, r)
                                : fmt("NMT command=0x%02X node=%u", m.command, m.node);
    }
    case can::kSyncId: {
      can::Sync m;
      const Reject r = can::decode(f, m);
      return r != Reject::kNone ? refused(f, r) : fmt("SYNC counter=%u", m.counter);
    }
    case can::kDriveFeedbackId: {
      can::DriveFeedback m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      std::string s =
          fmt("drive feedback seq=%u sync=%u statusword=0x%04X saturated=0x%02X pos=", m.seq,
              m.sync_counter, m.statusword, m.saturated_mask);
      for (std::size_t j = 0; j < kNumJoints; ++j)
        s += fmt(j == 0 ? "%u" : ",%u", m.position_counts[j]);
      return s;
    }
    case can::kDriveTorqueId: {
      can::DriveTorque m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      std::string s = fmt("drive torque actual seq=%u sync=%u torque_mNm=", m.seq, m.sync_counter);
      for (std::size_t j = 0; j < kNumJoints; ++j)
        s += fmt(j == 0 ? "%.3f" : ",%.3f", m.torque_actual_uNm[j] * 1e-3);
      return s;
    }
    case can::kDriveCommandId: {
      can::DriveCommand m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      std::string s = fmt("drive command seq=%u sync=%u controlword=0x%04X target_mNm=", m.seq,
                          m.sync_counter, m.controlword);
      for (std::size_t j = 0; j < kNumJoints; ++j)
        s += fmt(j == 0 ? "%.3f" : ",%.3f", m.target_torque_uNm[j] * 1e-3);
      s += " offset_mNm=";
      for (std::size_t j = 0; j < kNumJoints; ++j)
        s += fmt(j == 0 ? "%.3f" : ",%.3f", m.torque_offset_uNm[j] * 1e-3);
      return s;
    }
    case can::kFwStatusId: {
      can::FwStatus m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      return fmt(
          "firmware status seq=%u state=%s method=%s statusword=0x%04X faults=0x%X tick=%u "
          "bad_frames=%u deadline_misses=%u",
          m.seq, state_name(m.state), control::to_string(static_cast<control::Method>(m.method)),
          m.statusword, m.faults, m.tick, m.bad_frames, m.deadline_misses);
    }
    case can::kFwCommandId: {
      can::Command m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      return fmt("command %s token=%u argument=%u", command_name(static_cast<std::uint8_t>(m.code)),
                 m.token, m.argument);
    }
    case can::kFwReplyId: {
      can::Reply m;
      const Reject r = can::decode(f, m);
      if (r != Reject::kNone)
        return refused(f, r);
      return fmt("reply %s token=%u result=%s state=%s statusword=0x%04X faults=0x%X",
                 command_name(m.code), m.token,
                 control::to_string(static_cast<control::Refusal>(m.result)), state_name(m.state),
                 m.statusword, m.faults);
    }
    default:
      break;
  }
  for (const std::uint8_t node : {can::kDriveNode, can::kFirmwareNode}) {
    if (f.id == can::emcy_id(node)) {
      can::Emcy m;
      const Reject r = can::decode(f, node, m);
      if (r != Reject::kNone)
        return refused(f, r);
      return fmt("EMCY node=0x%02X code=0x%04X register=0x%02X reason=%s id/faults=0x%03X count=%u",
                 node, m.error_code, m.error_register,
                 can::to_string(static_cast<Reject>(m.reason)), m.frame_id, m.count);
    }
    if (f.id == can::heartbeat_id(node)) {
      can::Heartbeat m;
      const Reject r = can::decode(f, node, m);
      return r != Reject::kNone ? refused(f, r)
                                : fmt("heartbeat node=0x%02X state=0x%02X", node, m.state);
    }
  }
  return refused(f, Reject::kUnknownId);
}

bool decode_candump_file(const std::string& path, std::FILE* out, std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = path + ": cannot open";
    return false;
  }
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty())
      continue;
    double t = 0.0;
    std::string ifname;
    can::Frame f;
    if (!parse_candump_line(line, t, ifname, f)) {
      error = path + ":" + std::to_string(n) + ": not a candump log line: " + line;
      return false;
    }
    std::fprintf(out, "%.6f %s 0x%03X %s\n", t, ifname.c_str(), f.id & 0x1FFFFFFFu,
                 describe_frame(f).c_str());
  }
  return true;
}

}  // namespace ffdrive::sim
