#pragma once
// What a run needs to be reproduced and checked (host only): the command as run and where, the
// build's version and commit, the identity of every input file and the manifest of every file the
// run wrote (report.md's last section and manifest.json, which scripts/plot_report.py reads).

#include <cstdint>
#include <string>
#include <vector>

namespace ffdrive::sim {

struct FileIdentity {
  std::string path;  // as given on the command line (relative to the run's working directory)
  std::uintmax_t bytes = 0;
  std::uint32_t crc32 = 0;  // of the whole file (IEEE 802.3, as zlib.crc32 and params::crc32)
};

struct InputFile {
  std::string role;  // "teach points", "parameter file"
  FileIdentity file;
  std::string note;  // e.g. the built-in default, the parameter file's own CRC-32 field
};

struct OutputFile {
  std::string name;    // a plain file name inside the output folder
  std::string kind;    // "csv", "metrics", "report"
  std::string method;  // for a CSV: the run it logs ("pd", "complete_truth", ...)
  FileIdentity file;
};

struct RunRecord {
  std::string program;    // "ffdrive-sim"
  std::string version;    // cli::version_line()
  std::string commit;     // cli::commit()
  std::string command;    // argv, shell-quoted, exactly as run
  std::string cwd;        // the working directory of the run (absolute)
  std::string reproduce;  // a command that reruns it from any directory: cd CWD && EXE args
  std::vector<InputFile> inputs;
  std::vector<OutputFile> outputs;  // every file written, in order (manifest.json excepted)
};

// Bytes and CRC-32 of a file; false when it cannot be read.
bool identify_file(const std::string& path, FileIdentity& out);
// `dir`/`name` identified and appended to `record.outputs`; false when it cannot be read.
bool add_output(RunRecord& record, const std::string& dir, const std::string& name,
                const std::string& kind, const std::string& method = "");

// Markdown: how to reproduce the run, the inputs and the manifest (report.md's last section).
std::string run_record_markdown(const RunRecord& record);
// The same as JSON (manifest.json: "files" lists every file the run wrote but itself).
std::string manifest_json(const RunRecord& record);

// File names that an earlier run left in `dir` and this one will not write: the files listed in
// its manifest.json and the names of the known outputs (`known`), less `will_write`. Only plain
// names of regular files: nothing else in `dir` is touched.
std::vector<std::string> stale_outputs(const std::string& dir,
                                       const std::vector<std::string>& will_write,
                                       const std::vector<std::string>& known);

}  // namespace ffdrive::sim
