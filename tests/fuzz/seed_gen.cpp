// Writes the seed corpus of the fuzz harnesses (tests/fuzz/corpus/<harness>/): one valid input
// per frame type and command, a valid parameter file and its typical corruptions, and command /
// session scripts that reach enable, start, stop, a watchdog fault and its clear. The corpus is
// committed; rerun after a protocol or file-format change:
//   fuzz_seed_gen tests/fuzz/corpus
#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/node/serial_frame.hpp"
#include "ffdrive/params/param_file.hpp"
#include "fuzz_common.hpp"

using namespace ffdrive;
using Bytes = std::vector<std::uint8_t>;

namespace {

bool write(const std::string& path, const Bytes& b) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr)
    return false;
  const bool ok = std::fwrite(b.data(), 1, b.size(), f) == b.size();
  return std::fclose(f) == 0 && ok;
}

// A frame in the harnesses' [selector][format][payload] form.
void append_frame(Bytes& out, const can::Frame& f) {
  std::uint8_t sel = 0;
  for (std::size_t i = 0; i < fuzz::kNumIds; ++i) {
    if (fuzz::kIds[i] == f.id)
      sel = static_cast<std::uint8_t>(i);
  }
  out.push_back(sel);
  out.push_back(static_cast<std::uint8_t>((f.fd ? 0x80u : 0u) | f.len));
  for (std::size_t i = 0; i < f.len; ++i)
    out.push_back(f.data[i]);
}

// A frame as the UART framing puts it on the wire (node/serial_frame.hpp).
void append_serial(Bytes& out, std::uint32_t id, std::uint8_t len, bool fd, std::uint8_t fill) {
  hal::CanFrame f;
  f.id = id;
  f.len = len;
  f.fd = fd;
  for (std::size_t i = 0; i < len; ++i)
    f.data[i] = static_cast<std::uint8_t>(fill + 3 * i);
  std::uint8_t enc[node::kSerialMaxEncodedBytes];
  const std::size_t n = node::encode_serial_frame(f, enc, sizeof enc);
  out.insert(out.end(), enc, enc + n);
}

Bytes one(const can::Frame& f) {
  Bytes b;
  append_frame(b, f);
  return b;
}

can::Frame cmd_frame(can::CommandCode c, std::uint8_t arg = 0) {
  can::Frame f;
  can::Command m;
  m.code = c;
  m.token = 0x42;
  m.argument = arg;
  can::encode(m, f);
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr,
                 "usage: %s CORPUS_DIR (holding codec/ command/ session/ param_file/ "
                 "serial_frame/)\n",
                 argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  bool ok = true;
  can::Frame f;

  // ---- codec: one valid frame of every type ----
  can::encode(can::Sync{17}, f);
  ok &= write(dir + "/codec/sync", one(f));
  can::DriveFeedback fb;
  fb.seq = 7;
  fb.sync_counter = 3;
  fb.statusword = 0x0237;
  fb.saturated_mask = 0x05;
  fb.position_counts = {1000, 0xFFFFFF00u, 42, 0x80000000u, 7, 123456};
  can::encode(fb, f);
  ok &= write(dir + "/codec/feedback", one(f));
  can::DriveTorque ta;
  ta.seq = 8;
  ta.sync_counter = 3;
  ta.torque_actual_uNm = {250000, -1200000, 800000, -30000, 15000, -2000};
  can::encode(ta, f);
  ok &= write(dir + "/codec/torque_actual", one(f));
  can::DriveCommand dc;
  dc.seq = 9;
  dc.sync_counter = 3;
  dc.controlword = can::kCwEnableOperation;
  dc.target_torque_uNm = {1000, -2000, 3000, -4000, 5000, -6000};
  dc.torque_offset_uNm = {-100, 200, -300, 400, -500, 600};
  can::encode(dc, f);
  ok &= write(dir + "/codec/command_rpdo", one(f));
  can::FwStatus st;
  st.state = 3;
  st.method = 2;
  st.faults = 0x80;
  st.tick = 1234;
  can::encode(st, f);
  ok &= write(dir + "/codec/status", one(f));
  can::encode(can::Command{can::CommandCode::kSetMethod, 5, 1}, f);
  ok &= write(dir + "/codec/command", one(f));
  can::Command sp{can::CommandCode::kSetPayload, 6, 0, {}};
  can::payload_to_wire(robot::payload_of(robot::nominal()), sp.payload);
  can::encode(sp, f);
  ok &= write(dir + "/codec/set_payload", one(f));
  can::Reply rp;
  rp.code = 1;
  rp.token = 5;
  rp.state = 2;
  can::encode(rp, f);
  ok &= write(dir + "/codec/reply", one(f));
  can::Emcy em;
  em.error_code = can::kEmcyCommunication;
  em.error_register = 0x11;
  em.reason = 2;
  em.frame_id = 0x181;
  em.count = 1;
  can::encode(can::kFirmwareNode, em, f);
  ok &= write(dir + "/codec/emcy", one(f));
  can::encode(can::kDriveNode, can::Heartbeat{can::kHbOperational}, f);
  ok &= write(dir + "/codec/heartbeat", one(f));
  can::encode(can::Nmt{can::kNmtStop, 0}, f);
  ok &= write(dir + "/codec/nmt", one(f));

  // ---- param_file: valid (format 2, arm + payload), format 1, lumped, truncated, bit-flipped,
  // another robot, an unknown format version, a bad payload ----
  const params::RobotIdentity id = params::identity_of(robot::nominal());
  const params::ParamSet set = params::ParamSet::from(
      id, robot::nominal_model_params(robot::nominal()), params::kFlagIdentified);
  Bytes file(params::kFileSize);
  params::write_param_file(set, file.data(), file.size());
  ok &= write(dir + "/param_file/valid", file);
  Bytes v1(params::kFileSizeV1);
  params::write_param_file_v1(set, v1.data(), v1.size());
  ok &= write(dir + "/param_file/format_v1", v1);
  Bytes lumped(params::kFileSize);
  params::write_param_file(
      params::ParamSet::from(id, robot::standard_parameters(robot::nominal()), 0u), lumped.data(),
      lumped.size());
  ok &= write(dir + "/param_file/lumped", lumped);
  params::ParamSet heavy = set;
  heavy.payload.mass_kg = 12.0;  // refused: kBadPayload (the CRC is right)
  Bytes bad_payload(params::kFileSize);
  params::write_param_file(heavy, bad_payload.data(), bad_payload.size());
  ok &= write(dir + "/param_file/bad_payload", bad_payload);
  ok &= write(dir + "/param_file/truncated", Bytes(file.begin(), file.begin() + 300));
  Bytes flipped = file;
  flipped[100] ^= 0x10u;
  ok &= write(dir + "/param_file/bit_flipped", flipped);
  params::ParamSet other = set;
  other.identity.name[0] = 'X';
  Bytes wrong(params::kFileSize);
  params::write_param_file(other, wrong.data(), wrong.size());
  ok &= write(dir + "/param_file/other_robot", wrong);
  Bytes v3 = file;
  v3[4] = 3;
  ok &= write(dir + "/param_file/format_v3", v3);
  // CRC-valid sets no arm has (the plausibility rules, each with its own code; the command-line
  // tests run the programs on zero_mass): link 3 without mass, link 1 with ZZ = -50 kg m² (M(q)
  // indefinite), link 2 breaking the triangle inequality, joint 4 with negative viscous
  // friction, link 2 with a 1e4 kg m first moment.
  auto implausible = [&](const char* name, std::size_t index, double value, bool add) {
    params::ParamSet s = set;
    s.pi[index] = add ? s.pi[index] + value : value;
    Bytes b(params::kFileSize);
    params::write_param_file(s, b.data(), b.size());
    return write(dir + "/param_file/" + name, b);
  };
  const auto at = [](std::size_t link, int k) {
    return (link - 1) * static_cast<std::size_t>(robot::kParamsPerJoint) +
           static_cast<std::size_t>(k);
  };
  ok &= implausible("zero_mass", at(3, robot::kM), 0.0, false);
  ok &= implausible("indefinite_inertia", at(1, robot::kZZ), -50.0, false);
  ok &= implausible("triangle", at(2, robot::kYY), 0.006, true);
  ok &= implausible("negative_viscous", at(4, robot::kFV), -0.1, false);
  ok &= implausible("far_com", at(2, robot::kMX), 1e4, false);
  // Link 6 of 1.5e-172 kg with its COM 17 m out: mass and first moment square to zero (the
  // fuzzer found the loader once accepting it).
  {
    params::ParamSet s = set;
    s.pi[at(6, robot::kM)] = 1.5e-172;
    s.pi[at(6, robot::kMX)] = 17.0 * 1.5e-172;
    s.pi[at(6, robot::kMY)] = 0.0;
    s.pi[at(6, robot::kMZ)] = 0.0;
    Bytes b(params::kFileSize);
    params::write_param_file(s, b.data(), b.size());
    ok &= write(dir + "/param_file/tiny_far_com", b);
  }

  // ---- command: ticks, enable, start, stop, lost feedback (watchdog), clear, method ----
  auto cmd = [](Bytes& b, can::CommandCode c, std::uint8_t arg = 0) {
    b.push_back(0x20);  // a 0x610 frame, classic, 8 bytes as given
    const can::Frame fr = cmd_frame(c, arg);
    for (std::size_t i = 0; i < 8; ++i)
      b.push_back(fr.data[i]);
  };
  Bytes c1;
  c1.push_back(0x84);  // 5 ticks with feedback
  cmd(c1, can::CommandCode::kEnable);
  c1.push_back(0x8F);
  cmd(c1, can::CommandCode::kSetMethod, 1);
  cmd(c1, can::CommandCode::kStart);
  c1.push_back(0x8F);
  c1.push_back(0x8F);
  cmd(c1, can::CommandCode::kStop);
  c1.push_back(0x8F);
  c1.push_back(0xCF);  // 16 ticks without feedback
  c1.push_back(0xCF);
  cmd(c1, can::CommandCode::kClearFault);  // refused: the cause is gone only with feedback
  c1.push_back(0x84);
  cmd(c1, can::CommandCode::kClearFault);
  cmd(c1, can::CommandCode::kStatusRequest);
  cmd(c1, can::CommandCode::kDisable);
  ok &= write(dir + "/command/enable_start_stop_fault_clear", c1);
  // Set payload (FD 48): told in disabled, refused while tracking and for 12 kg, then none.
  auto payload_cmd = [](Bytes& b, double mass_kg) {
    can::Command m{can::CommandCode::kSetPayload, 0x43, 0, {}};
    robot::Payload p = robot::scaled_payload(robot::nominal(), 3.0);
    p.mass_kg = mass_kg;
    can::payload_to_wire(p, m.payload);
    can::Frame fr;
    can::encode(m, fr);
    b.push_back(0x38);  // a 0x610 frame, FD, length byte follows
    b.push_back(fr.len);
    for (std::size_t i = 0; i < fr.len; ++i)
      b.push_back(fr.data[i]);
  };
  Bytes c3;
  c3.push_back(0x84);
  payload_cmd(c3, 1.5);
  c3.push_back(0x80);
  cmd(c3, can::CommandCode::kEnable);
  c3.push_back(0x8F);
  cmd(c3, can::CommandCode::kStart);
  c3.push_back(0x84);
  payload_cmd(c3, 3.0);   // refused: tracking
  payload_cmd(c3, 12.0);  // refused: mass
  cmd(c3, can::CommandCode::kStop);
  c3.push_back(0x8F);
  c3.push_back(0x8F);
  payload_cmd(c3, 3.0);
  c3.push_back(0x80);
  ok &= write(dir + "/command/set_payload", c3);
  Bytes c2;
  cmd(c2, can::CommandCode::kStart);  // refused in boot
  c2.push_back(0x40);                 // zeroed reserved bytes, code 0 (unknown)
  for (int i = 0; i < 8; ++i)
    c2.push_back(0);
  ok &= write(dir + "/command/refusals", c2);

  // ---- session: ticks with feedback, commands, lost/late/duplicate feedback, bad frames ----
  Bytes s1;
  for (int i = 0; i < 5; ++i)
    s1.push_back(0x00);
  s1.push_back(0x05);  // command: enable
  s1.push_back(0x01);
  s1.push_back(0x10);
  s1.push_back(0x00);
  for (int i = 0; i < 10; ++i)
    s1.push_back(0x00);
  s1.push_back(0x05);  // start
  s1.push_back(0x03);
  s1.push_back(0x11);
  s1.push_back(0x00);
  for (int i = 0; i < 20; ++i) {
    s1.push_back(0x08);  // feedback moving by +1 count per joint
    for (int j = 0; j < 6; ++j)
      s1.push_back(0x01);
  }
  for (int i = 0; i < 22; ++i)
    s1.push_back(0x02);  // lost: watchdog
  s1.push_back(0x1B);    // late + duplicate
  s1.push_back(0x06);    // corrupted feedback
  s1.push_back(0x03);
  s1.push_back(0xFF);
  s1.push_back(0x04);  // a stray frame
  append_frame(s1, cmd_frame(can::CommandCode::kClearFault));
  ok &= write(dir + "/session/run_fault_clear", s1);

  // The UART framing: every classic and FD length in one stream; noise, a cut frame and frames
  // with zeros (many COBS runs) in another.
  Bytes all_lengths;
  for (std::uint8_t len = 0; len <= 8; ++len)
    append_serial(all_lengths, 0x100u + len, len, false, len);
  for (int n : {12, 16, 20, 24, 32, 48, 64}) {
    const auto len = static_cast<std::uint8_t>(n);
    append_serial(all_lengths, 0x600u + len, len, true, len);
  }
  ok &= write(dir + "/serial_frame/all_lengths", all_lengths);
  Bytes noisy{0x11, 0x22, 0x33, 0xFF};
  Bytes cut;
  append_serial(cut, 0x181, 8, false, 1);
  noisy.insert(noisy.end(), cut.begin(), cut.begin() + 7);
  append_serial(noisy, 0x000, 64, true, 0);  // id 0, a zero first byte: runs of every length
  append_serial(noisy, 0x7FF, 0, false, 0);
  noisy.push_back(0x00);
  noisy.push_back(0x00);
  ok &= write(dir + "/serial_frame/noise_cut_zeros", noisy);

  if (!ok) {
    std::fprintf(stderr, "seed_gen: cannot write under %s\n", dir.c_str());
    return 1;
  }
  return 0;
}
