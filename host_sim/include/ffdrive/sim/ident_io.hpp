#pragma once
// Files of the identification workflow (host only): the excitation coefficients, the 1 kHz data
// log, the parameter file (read from disk into a buffer, validated by the core's parser), the
// generated header the target build compiles in, and the JSON/Markdown reports.
// docs/identification.md describes every format.

#include <string>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/base_params.hpp"
#include "ffdrive/sim/ident.hpp"

namespace ffdrive::sim {

// Excitation: "# ffdrive excitation v1", key,value lines, then one row per joint
// (joint,q0_rad,a1..aH,b1..bH).
bool write_excitation(const std::string& path, const Excitation& e, std::string* error);
bool read_excitation(const std::string& path, Excitation& e, std::string* error);

// Data log CSV: time_s,q1_rad..q6_rad,tau1_Nm..tau6_Nm (joint side), one row per tick; when
// the run's payload is known, a first line "# payload mass_kg com_m inertia_com_kgm2,m,cx,cy,
// cz,Ixx,Iyy,Izz,Ixy,Ixz,Iyz" before the header (read back into IdentData::payload, validated).
bool write_ident_data(const std::string& path, const IdentData& d, std::string* error);
bool read_ident_data(const std::string& path, IdentData& d, std::string* error);

// Reads at most kFileSize + 1 bytes (format 2, or a shorter format-1 file) and hands them to
// params::parse_param_file. On any failure
// `out` is untouched and *message says which file and why, in the loader's words
// (params::describe: "params.ffp: parameter file corrupt: CRC-32 does not match its contents",
// "params.ffp: parameter file implausible: link 1 mass 0 kg (must be > 0)"). *code gets the
// parser's code (kNullBuffer when the file could not be read).
bool load_param_file(const std::string& path, const params::RobotIdentity& expected,
                     params::ParamSet& out, std::string* message,
                     params::ParamError* code = nullptr);
bool save_param_file(const std::string& path, const params::ParamSet& set, std::string* error);

// C++ header holding the file's bytes (constexpr array) for the target build; the firmware runs
// them through params::parse_param_file at boot like any file.
std::string compiled_params_header(const params::ParamSet& set, const std::string& note);

// Per base parameter: name (its combination), identified value and standard deviation, truth
// and nominal (when given, may be empty vectors), error against the truth.
std::string base_params_markdown(const BaseParams& bp, const Identified& id,
                                 const Eigen::VectorXd& beta_truth,
                                 const Eigen::VectorXd& beta_nominal);
std::string identification_json(const BaseParams& bp, const Identified& id,
                                const Eigen::VectorXd& beta_truth,
                                const Eigen::VectorXd& beta_nominal, double excitation_cond);

// The identification's bounds on the held-out path (docs/identification.md §7): 5 % of peak
// on J1-3, 10 % on J4-6.
JointVec<double> rel_rms_limits();
std::string validation_json(const TorqueCheck& c, const std::string& path_label,
                            const std::string& tracking_json);

bool write_text(const std::string& path, const std::string& text, std::string* error);

}  // namespace ffdrive::sim
