// Files of the identification workflow (see ident_io.hpp).
#include "ffdrive/sim/ident_io.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace ffdrive::sim {

namespace {

constexpr Eigen::Index kNe = static_cast<Eigen::Index>(kNumJoints);
constexpr const char* kPayloadLine = "# payload mass_kg com_m inertia_com_kgm2";

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// JSON number; non-finite values become null.
std::string jnum(double v) {
  return std::isfinite(v) ? fmt("%.10g", v) : std::string("null");
}

std::string jvec(const JointVec<double>& v) {
  std::string s = "[";
  for (Eigen::Index j = 0; j < v.size(); ++j) {
    s += (j ? ", " : "") + jnum(v(j));
  }
  return s + "]";
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

bool to_double(const std::string& s, double& v) {
  if (s.empty())
    return false;
  char* end = nullptr;
  errno = 0;
  v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0' && errno == 0 && std::isfinite(v);
}

bool set_error(std::string* error, const std::string& msg) {
  if (error != nullptr)
    *error = msg;
  return false;
}

// "beta7 = ZZ5 +1 YY6 ..." -> "ZZ5 +1 YY6 ..." for table cells.
std::vector<std::string> combination_names(const BaseParams& bp) {
  std::vector<std::string> names;
  std::istringstream in(describe(bp));
  std::string line;
  while (std::getline(in, line)) {
    const auto eq = line.find(" = ");
    names.push_back(eq == std::string::npos ? line : line.substr(eq + 3));
  }
  return names;
}

}  // namespace

bool write_text(const std::string& path, const std::string& text, std::string* error) {
  std::ofstream f(path, std::ios::binary);
  if (!f)
    return set_error(error, "cannot open " + path + " for writing");
  f << text;
  f.close();
  if (!f)
    return set_error(error, "cannot write " + path);
  return true;
}

// --- excitation
// -------------------------------------------------------------------------------

bool write_excitation(const std::string& path, const Excitation& e, std::string* error) {
  std::string s = "# ffdrive excitation v1\n";
  s += "base_frequency_Hz," + fmt("%.17g", e.base_frequency_Hz) + "\n";
  s += "harmonics," + std::to_string(e.harmonics) + "\n";
  s += "periods," + std::to_string(e.periods) + "\n";
  s += "condition_number," + fmt("%.17g", e.condition_number) + "\n";
  s += "initial_condition_number," + fmt("%.17g", e.initial_condition_number) + "\n";
  s += "joint,q0_rad";
  for (int k = 1; k <= e.harmonics; ++k)
    s += ",a" + std::to_string(k) + "_rad_s";
  for (int k = 1; k <= e.harmonics; ++k)
    s += ",b" + std::to_string(k) + "_rad_s";
  s += "\n";
  for (Eigen::Index j = 0; j < kNe; ++j) {
    s += std::to_string(j + 1) + "," + fmt("%.17g", e.q0_rad(j));
    for (Eigen::Index k = 0; k < e.harmonics; ++k)
      s += "," + fmt("%.17g", e.a(j, k));
    for (Eigen::Index k = 0; k < e.harmonics; ++k)
      s += "," + fmt("%.17g", e.b(j, k));
    s += "\n";
  }
  return write_text(path, s, error);
}

bool read_excitation(const std::string& path, Excitation& out, std::string* error) {
  std::ifstream f(path);
  if (!f)
    return set_error(error, "cannot open excitation file " + path);
  std::string line;
  int lineno = 0;
  auto bad = [&](const std::string& why) {
    return set_error(error, path + ":" + std::to_string(lineno) + ": " + why);
  };
  if (!std::getline(f, line) || line.rfind("# ffdrive excitation v1", 0) != 0) {
    lineno = 1;
    return bad(
        "not an ffdrive excitation file (first line must be '# ffdrive "
        "excitation v1')");
  }
  ++lineno;
  Excitation e;
  bool have_f = false, have_h = false, have_p = false;
  int rows = 0;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty())
      continue;
    const auto cells = split(line, ',');
    if (cells[0] == "joint")
      continue;
    if (cells.size() == 2) {
      double v = 0.0;
      if (!to_double(cells[1], v))
        return bad("'" + cells[1] + "' is not a number");
      if (cells[0] == "base_frequency_Hz") {
        if (!(v > 0.0 && v <= 10.0))
          return bad("base_frequency_Hz must be in (0, 10]");
        e.base_frequency_Hz = v;
        have_f = true;
      } else if (cells[0] == "harmonics") {
        if (!(v >= 1.0 && v <= 50.0 && v == std::floor(v)))
          return bad("harmonics must be a whole number from 1 to 50");
        e.harmonics = static_cast<int>(v);
        e.a = Eigen::MatrixXd::Zero(kNe, e.harmonics);
        e.b = Eigen::MatrixXd::Zero(kNe, e.harmonics);
        have_h = true;
      } else if (cells[0] == "periods") {
        if (!(v >= 1.0 && v <= 100.0 && v == std::floor(v)))
          return bad("periods must be a whole number from 1 to 100");
        e.periods = static_cast<int>(v);
        have_p = true;
      } else if (cells[0] == "condition_number") {
        e.condition_number = v;
      } else if (cells[0] == "initial_condition_number") {
        e.initial_condition_number = v;
      } else {
        return bad("unknown key '" + cells[0] + "'");
      }
      continue;
    }
    if (!have_h)
      return bad("joint rows before the 'harmonics' line");
    if (cells.size() != static_cast<std::size_t>(2 + 2 * e.harmonics))
      return bad("a joint row needs " + std::to_string(2 + 2 * e.harmonics) + " columns, not " +
                 std::to_string(cells.size()));
    double jv = 0.0;
    if (!to_double(cells[0], jv) || jv != static_cast<double>(rows + 1))
      return bad("joint rows must be numbered 1..6 in order");
    std::vector<double> v(cells.size());
    for (std::size_t c = 1; c < cells.size(); ++c) {
      if (!to_double(cells[c], v[c]))
        return bad("'" + cells[c] + "' is not a number");
    }
    const Eigen::Index j = rows;
    e.q0_rad(j) = v[1];
    for (Eigen::Index k = 0; k < e.harmonics; ++k) {
      e.a(j, k) = v[static_cast<std::size_t>(2 + k)];
      e.b(j, k) = v[static_cast<std::size_t>(2 + e.harmonics + k)];
    }
    if (++rows > static_cast<int>(kNumJoints))
      return bad("more than 6 joint rows");
  }
  if (!have_f || !have_h || !have_p)
    return set_error(error, path + ": base_frequency_Hz, harmonics and periods are required");
  if (rows != static_cast<int>(kNumJoints))
    return set_error(error, path + ": needs 6 joint rows, has " + std::to_string(rows));
  out = e;
  return true;
}

// --- data log
// ---------------------------------------------------------------------------------

bool write_ident_data(const std::string& path, const IdentData& d, std::string* error) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr)
    return set_error(error, "cannot open " + path + " for writing");
  if (d.payload_known) {
    // The run's payload, for identify to subtract (kPayloadLine and its ten numbers).
    const Mat3<double>& i = d.payload.inertia_com_kgm2;
    std::fprintf(f, "%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                 kPayloadLine, d.payload.mass_kg, d.payload.com_m.x(), d.payload.com_m.y(),
                 d.payload.com_m.z(), i(0, 0), i(1, 1), i(2, 2), i(0, 1), i(0, 2), i(1, 2));
  }
  std::fprintf(f, "time_s");
  for (int j = 1; j <= 6; ++j)
    std::fprintf(f, ",q%d_rad", j);
  for (int j = 1; j <= 6; ++j)
    std::fprintf(f, ",tau%d_Nm", j);
  std::fprintf(f, "\n");
  for (std::size_t i = 0; i < d.time_s.size(); ++i) {
    std::fprintf(f, "%.6f", d.time_s[i]);
    for (Eigen::Index j = 0; j < kNe; ++j)
      std::fprintf(f, ",%.12g", d.q_rad[i](j));
    for (Eigen::Index j = 0; j < kNe; ++j)
      std::fprintf(f, ",%.9g", d.tau_Nm[i](j));
    std::fprintf(f, "\n");
  }
  const bool ok = std::fclose(f) == 0;
  return ok ? true : set_error(error, "cannot write " + path);
}

bool read_ident_data(const std::string& path, IdentData& out, std::string* error) {
  std::ifstream f(path);
  if (!f)
    return set_error(error, "cannot open data file " + path);
  std::string line;
  IdentData d;
  int lineno = 1;
  if (std::getline(f, line) && line.rfind(kPayloadLine, 0) == 0) {
    // Optional first line: the payload mounted during the run.
    const auto cells = split(line, ',');
    double v[10];
    if (cells.size() != 11 || cells[0] != kPayloadLine)
      return set_error(error,
                       path + ":1: the payload line needs " + std::string(kPayloadLine) +
                           " and 10 numbers (mass_kg, com_m x y z, Ixx Iyy Izz Ixy Ixz Iyz)");
    for (std::size_t c = 0; c < 10; ++c) {
      if (!to_double(cells[c + 1], v[c]))
        return set_error(error, path + ":1: '" + cells[c + 1] + "' is not a finite number");
    }
    d.payload.mass_kg = v[0];
    d.payload.com_m = Vec3<double>(v[1], v[2], v[3]);
    d.payload.inertia_com_kgm2 << v[4], v[7], v[8], v[7], v[5], v[9], v[8], v[9], v[6];
    if (const robot::PayloadError pe = robot::validate_payload(d.payload);
        pe != robot::PayloadError::kOk)
      return set_error(error, path + ":1: " + robot::to_string(pe));
    d.payload_known = true;
    ++lineno;
    std::getline(f, line);
  }
  if (split(line, ',').size() != 13 || line.rfind("time_s,q1_rad", 0) != 0) {
    return set_error(error, path + ":" + std::to_string(lineno) +
                                ": header must be time_s,q1_rad..q6_rad,tau1_Nm..tau6_Nm");
  }
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty())
      continue;
    const auto cells = split(line, ',');
    if (cells.size() != 13)
      return set_error(error, path + ":" + std::to_string(lineno) + ": needs 13 columns, has " +
                                  std::to_string(cells.size()));
    double v[13];
    for (std::size_t c = 0; c < 13; ++c) {
      if (!to_double(cells[c], v[c]))
        return set_error(error, path + ":" + std::to_string(lineno) + ": '" + cells[c] +
                                    "' is not a finite number");
    }
    if (!d.time_s.empty() && !(v[0] > d.time_s.back()))
      return set_error(error, path + ":" + std::to_string(lineno) + ": time must increase");
    JointVec<double> q, tau;
    for (Eigen::Index j = 0; j < kNe; ++j) {
      q(j) = v[1 + j];
      tau(j) = v[7 + j];
    }
    d.time_s.push_back(v[0]);
    d.q_rad.push_back(q);
    d.tau_Nm.push_back(tau);
  }
  if (d.time_s.size() < 100)
    return set_error(error, path + ": fewer than 100 samples");
  out = std::move(d);
  return true;
}

// --- parameter file
// ---------------------------------------------------------------------------

bool load_param_file(const std::string& path, const params::RobotIdentity& expected,
                     params::ParamSet& out, std::string* message, params::ParamError* code) {
  if (code != nullptr)
    *code = params::ParamError::kNullBuffer;
  std::ifstream f(path, std::ios::binary);
  if (!f)
    return set_error(message, path + ": cannot open parameter file");
  // One byte more than the format so an over-long file is seen as such.
  std::vector<std::uint8_t> buf(params::kFileSize + 1);
  f.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  const auto n = static_cast<std::size_t>(f.gcount());
  if (f.bad())
    return set_error(message, path + ": read error");
  params::ParamSet next;
  params::ParamDetail why;
  const params::ParamError e = params::parse_param_file(buf.data(), n, expected, next, &why);
  if (code != nullptr)
    *code = e;
  if (e != params::ParamError::kOk) {
    char text[256];
    params::describe(why, text, sizeof text);  // the loader's own message (link, quantity)
    return set_error(message, path + ": " + text);
  }
  out = next;
  return true;
}

bool save_param_file(const std::string& path, const params::ParamSet& set, std::string* error) {
  std::uint8_t buf[params::kFileSize];
  if (params::write_param_file(set, buf, sizeof buf) != params::kFileSize)
    return set_error(error, "cannot serialise the parameter set");
  return write_text(path, std::string(reinterpret_cast<const char*>(buf), sizeof buf), error);
}

std::string compiled_params_header(const params::ParamSet& set, const std::string& note) {
  std::uint8_t buf[params::kFileSize];
  params::write_param_file(set, buf, sizeof buf);
  std::string s =
      "#pragma once\n"
      "// GENERATED by `ffdrive-ident header` -- do not edit. " +
      note +
      "\n"
      "// The dynamic-parameter file compiled into the target image. The "
      "firmware validates it\n"
      "// at boot with params::parse_param_file like a file read from storage "
      "(CRC, version,\n"
      "// robot identity), so a stale header for another robot is refused, not "
      "used.\n"
      "#include <cstdint>\n\n"
      "#include \"ffdrive/params/param_file.hpp\"\n\n"
      "namespace ffdrive::params {\n\n"
      "// Boot: ParamStore::load(kCompiledParamFile, kFileSize); a refusal keeps the CAD set.\n"
      "// clang-format off\n"
      "inline constexpr std::uint8_t kCompiledParamFile[kFileSize] = {\n";
  for (std::size_t i = 0; i < params::kFileSize; ++i) {
    char b[8];
    std::snprintf(b, sizeof b, "0x%02X,", buf[i]);
    s += (i % 12 == 0 ? "    " : " ") + std::string(b);
    if (i % 12 == 11 || i + 1 == params::kFileSize)
      s += "\n";
  }
  s += "};\n// clang-format on\n\n}  // namespace ffdrive::params\n";
  return s;
}

// --- reports
// ----------------------------------------------------------------------------------

std::string base_params_markdown(const BaseParams& bp, const Identified& id,
                                 const Eigen::VectorXd& beta_truth,
                                 const Eigen::VectorXd& beta_nominal) {
  const auto names = combination_names(bp);
  const bool truth = beta_truth.size() == bp.num_base;
  const bool nominal = beta_nominal.size() == bp.num_base;
  const bool arm = id.payload_known && id.beta_payload.size() == bp.num_base;
  std::string r =
      "| β | combination | identified | ±σ | truth | error vs "
      "truth | nominal (CAD) |" +
      std::string(arm ? " arm (payload subtracted) |" : "") +
      "\n"
      "|---|---|---|---|---|---|---|" +
      (arm ? "---|" : "") + "\n";
  for (int k = 0; k < bp.num_base; ++k) {
    const auto e = static_cast<Eigen::Index>(k);
    r += "| β" + std::to_string(k + 1) + " | " + names[static_cast<std::size_t>(k)] + " | " +
         fmt("%.5g", id.beta(e)) + " | " + fmt("%.2g", id.beta_std(e)) + " | ";
    if (truth) {
      const double err = id.beta(e) - beta_truth(e);
      const double rel = std::abs(beta_truth(e)) > 1e-12 ? err / std::abs(beta_truth(e)) : 0.0;
      r += fmt("%.5g", beta_truth(e)) + " | " + fmt("%+.3g", err) +
           (std::abs(beta_truth(e)) > 1e-12 ? " (" + fmt("%+.1f", 100.0 * rel) + " %)" : "") +
           " | ";
    } else {
      r += "– | – | ";
    }
    r += (nominal ? fmt("%.5g", beta_nominal(e)) : std::string("–")) + " |";
    if (arm)
      r += " " + fmt("%.5g", id.beta(e) - id.beta_payload(e)) + " |";
    r += "\n";
  }
  return r;
}

std::string identification_json(const BaseParams& bp, const Identified& id,
                                const Eigen::VectorXd& beta_truth,
                                const Eigen::VectorXd& beta_nominal, double excitation_cond) {
  const auto names = combination_names(bp);
  std::string s = "{\n";
  s += "  \"num_base\": " + std::to_string(bp.num_base) + ",\n";
  s += "  \"rows\": " + std::to_string(id.rows) + ",\n";
  s += "  \"excitation_condition_number\": " + jnum(excitation_cond) + ",\n";
  s += "  \"data_condition_number\": " + jnum(id.condition_number) + ",\n";
  s += "  \"residual_rms_Nm\": " + jvec(id.residual_rms_Nm) + ",\n";
  s += "  \"offset_Nm\": " + jvec(id.offset_Nm) + ",\n";
  s += "  \"consistent_fit_used\": " + std::string(id.consistent_used ? "true" : "false") + ",\n";
  s += "  \"consistent_fit_chi2_increase\": " + jnum(id.consistent.chi2_increase) + ",\n";
  s += "  \"unconstrained_consistency\": \"" + id.unconstrained.summary + "\",\n";
  s += "  \"physically_consistent\": " + std::string(id.consistency.all_ok ? "true" : "false") +
       ",\n";
  s += "  \"consistency\": \"" + id.consistency.summary + "\",\n";
  // The payload subtracted (the run's load data, written beside the arm to the file).
  const Mat3<double>& pin = id.payload.inertia_com_kgm2;
  s += "  \"payload_known\": " + std::string(id.payload_known ? "true" : "false") + ",\n";
  s += "  \"payload\": {\"mass_kg\": " + jnum(id.payload.mass_kg) + ", \"com_m\": [" +
       jnum(id.payload.com_m.x()) + ", " + jnum(id.payload.com_m.y()) + ", " +
       jnum(id.payload.com_m.z()) + "], \"inertia_com_kgm2\": [" + jnum(pin(0, 0)) + ", " +
       jnum(pin(1, 1)) + ", " + jnum(pin(2, 2)) + ", " + jnum(pin(0, 1)) + ", " + jnum(pin(0, 2)) +
       ", " + jnum(pin(1, 2)) + "]},\n";
  s += "  \"base_parameters\": [\n";
  for (int k = 0; k < bp.num_base; ++k) {
    const auto e = static_cast<Eigen::Index>(k);
    s += "    {\"name\": \"beta" + std::to_string(k + 1) + "\", \"combination\": \"" +
         names[static_cast<std::size_t>(k)] + "\", \"identified\": " + jnum(id.beta(e)) +
         ", \"std\": " + jnum(id.beta_std(e));
    // "identified" and "consistent" measure the arm with the run's payload (as truth and
    // nominal, to_base of whole descriptions); "identified_arm": the payload subtracted.
    const bool arm = id.beta_payload.size() == bp.num_base;
    if (arm)
      s += ", \"identified_arm\": " + jnum(id.beta(e) - id.beta_payload(e));
    if (id.consistent.beta.size() == bp.num_base)
      s += ", \"consistent\": " + jnum(id.consistent.beta(e) + (arm ? id.beta_payload(e) : 0.0));
    if (beta_truth.size() == bp.num_base)
      s += ", \"truth\": " + jnum(beta_truth(e));
    if (beta_nominal.size() == bp.num_base)
      s += ", \"nominal\": " + jnum(beta_nominal(e));
    s += std::string("}") + (k + 1 < bp.num_base ? "," : "") + "\n";
  }
  s += "  ]\n}\n";
  return s;
}

JointVec<double> rel_rms_limits() {
  return (JointVec<double>() << 0.05, 0.05, 0.05, 0.10, 0.10, 0.10).finished();
}

std::string validation_json(const TorqueCheck& c, const std::string& path_label,
                            const std::string& tracking_json) {
  const JointVec<double> lim = rel_rms_limits();
  bool pass = true;
  for (Eigen::Index j = 0; j < kNe; ++j)
    pass = pass && c.rel_rms_error(j) <= lim(j);
  std::string s = "{\n";
  s += "  \"path\": \"" + path_label + "\",\n";
  s += "  \"rel_rms_error\": " + jvec(c.rel_rms_error) + ",\n";
  s += "  \"rel_rms_limit\": " + jvec(lim) + ",\n";
  s += "  \"rms_error_Nm\": " + jvec(c.rms_error_Nm) + ",\n";
  s += "  \"peak_measured_Nm\": " + jvec(c.peak_measured_Nm) + ",\n";
  s += "  \"pass\": " + std::string(pass ? "true" : "false");
  if (!tracking_json.empty())
    s += ",\n  \"tracking\": " + tracking_json;
  s += "\n}\n";
  return s;
}

}  // namespace ffdrive::sim
