#include "ffdrive/sim/run_record.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "ffdrive/params/param_file.hpp"

namespace ffdrive::sim {

namespace {

std::string hex32(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08x", static_cast<unsigned>(v));
  return b;
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      o += '\\';
      o += ch;
    } else if (c < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", static_cast<unsigned>(c));
      o += b;
    } else {
      o += ch;
    }
  }
  return o + "\"";
}

// A manifest name may be removed only when it is a plain file name of an output.
bool plain_output_name(const std::string& n) {
  if (n.empty() || n[0] == '.' || n.find_first_of("/\\") != std::string::npos)
    return false;
  for (const char* ext : {".csv", ".json", ".md", ".png"}) {
    const std::string e = ext;
    if (n.size() > e.size() && n.compare(n.size() - e.size(), e.size(), e) == 0)
      return true;
  }
  return false;
}

// The "name" values of an earlier manifest.json (written by manifest_json below).
std::vector<std::string> manifest_names(const std::string& path) {
  std::vector<std::string> names;
  std::ifstream f(path, std::ios::binary);
  if (!f)
    return names;
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const std::string key = "\"name\": \"";
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at)) {
    at += key.size();
    const std::size_t end = text.find('"', at);
    if (end == std::string::npos)
      break;
    names.push_back(text.substr(at, end - at));
  }
  return names;
}

}  // namespace

bool identify_file(const std::string& path, FileIdentity& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f)
    return false;
  std::uint32_t crc = 0xFFFFFFFFu;
  std::uintmax_t bytes = 0;
  std::vector<char> buf(1 << 16);
  while (f) {
    f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<std::size_t>(f.gcount());
    crc = params::detail::crc32_update(crc, reinterpret_cast<const std::uint8_t*>(buf.data()), n);
    bytes += n;
  }
  if (f.bad())
    return false;
  out.path = path;
  out.bytes = bytes;
  out.crc32 = crc ^ 0xFFFFFFFFu;
  return true;
}

bool add_output(RunRecord& record, const std::string& dir, const std::string& name,
                const std::string& kind, const std::string& method) {
  OutputFile o;
  o.name = name;
  o.kind = kind;
  o.method = method;
  if (!identify_file(dir + "/" + name, o.file))
    return false;
  o.file.path = name;
  record.outputs.push_back(o);
  return true;
}

std::string run_record_markdown(const RunRecord& r) {
  std::string s = "## Reproduce this run\n\n";
  s += "Built as `" + r.version + "`. The command as it was run, in `" + r.cwd + "`:\n\n";
  s += "```sh\n" + r.command + "\n```\n\n";
  s += "The same from any directory (with this build; it rewrites the output folder):\n\n";
  s += "```sh\n" + r.reproduce + "\n```\n\n";
  if (!r.inputs.empty()) {
    s += "Inputs:\n\n| input | file | bytes | CRC-32 | |\n|---|---|---:|---|---|\n";
    for (const InputFile& in : r.inputs) {
      s += "| " + in.role + " | `" + in.file.path + "` | " + std::to_string(in.file.bytes) + " | " +
           hex32(in.file.crc32) + " | " + in.note + " |\n";
    }
    s += "\n";
  }
  s += "Files this run wrote (`manifest.json` lists them for `scripts/plot_report.py`; CRC-32 of "
       "the whole file, as Python's `zlib.crc32`):\n\n| file | what | bytes | CRC-32 |\n"
       "|---|---|---:|---|\n";
  for (const OutputFile& o : r.outputs) {
    const std::string what = o.kind == "csv" ? "per-tick log of `" + o.method + "`" : o.kind;
    s += "| `" + o.name + "` | " + what + " | " + std::to_string(o.file.bytes) + " | " +
         hex32(o.file.crc32) + " |\n";
  }
  s += "| `report.md` | this report | | |\n";
  s += "| `manifest.json` | this list as JSON | | |\n";
  return s;
}

std::string manifest_json(const RunRecord& r) {
  std::string s = "{\n";
  s += "  \"program\": " + json_string(r.program) + ",\n";
  s += "  \"version\": " + json_string(r.version) + ",\n";
  s += "  \"commit\": " + json_string(r.commit) + ",\n";
  s += "  \"command\": " + json_string(r.command) + ",\n";
  s += "  \"cwd\": " + json_string(r.cwd) + ",\n";
  s += "  \"reproduce\": " + json_string(r.reproduce) + ",\n";
  s += "  \"inputs\": [";
  for (std::size_t i = 0; i < r.inputs.size(); ++i) {
    const InputFile& in = r.inputs[i];
    s += std::string(i ? "," : "") + "\n    {\"role\": " + json_string(in.role) +
         ", \"path\": " + json_string(in.file.path) +
         ", \"bytes\": " + std::to_string(in.file.bytes) +
         ", \"crc32\": " + json_string(hex32(in.file.crc32)) + "}";
  }
  s += r.inputs.empty() ? "],\n" : "\n  ],\n";
  s += "  \"files\": [";
  for (std::size_t i = 0; i < r.outputs.size(); ++i) {
    const OutputFile& o = r.outputs[i];
    s += std::string(i ? "," : "") + "\n    {\"name\": " + json_string(o.name) +
         ", \"kind\": " + json_string(o.kind) +
         (o.method.empty() ? "" : ", \"method\": " + json_string(o.method)) +
         ", \"bytes\": " + std::to_string(o.file.bytes) +
         ", \"crc32\": " + json_string(hex32(o.file.crc32)) + "}";
  }
  s += r.outputs.empty() ? "]\n" : "\n  ]\n";
  return s + "}\n";
}

std::vector<std::string> stale_outputs(const std::string& dir,
                                       const std::vector<std::string>& will_write,
                                       const std::vector<std::string>& known) {
  std::vector<std::string> candidates = manifest_names(dir + "/manifest.json");
  candidates.insert(candidates.end(), known.begin(), known.end());
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  std::vector<std::string> stale;
  for (const std::string& n : candidates) {
    std::error_code ec;
    if (plain_output_name(n) &&
        std::find(will_write.begin(), will_write.end(), n) == will_write.end() &&
        std::filesystem::is_regular_file(dir + "/" + n, ec))
      stale.push_back(n);
  }
  return stale;
}

}  // namespace ffdrive::sim
