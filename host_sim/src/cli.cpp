#include "ffdrive/sim/cli.hpp"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#include "ffdrive/version.hpp"

namespace ffdrive::sim::cli {

const char* build_commit();  // generated at build time (cmake/commit.cmake)

namespace {

constexpr std::size_t kNameColumn = 30;  // help: options in the first 30 columns
constexpr std::size_t kLineWidth = 80;

// Word wrap to `width`, keeping the text's own line breaks.
std::string wrap(const std::string& text, std::size_t width) {
  std::string out, line, word;
  auto flush_word = [&] {
    if (word.empty())
      return;
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
    word.clear();
  };
  for (char c : text) {
    if (c == ' ') {
      flush_word();
    } else if (c == '\n') {
      flush_word();
      out += line + "\n";
      line.clear();
    } else {
      word += c;
    }
  }
  flush_word();
  return out + line;
}

// Every option as "--name TYPE" and its help followed by its range or choices, default and
// whether it is required, wrapped beside the names.
class Formatter final : public CLI::Formatter {
 public:
  Formatter() { column_width(kNameColumn); }

  std::string make_option_opts(const CLI::Option* opt) const override {
    if (opt->get_type_size() == 0)
      return "";  // a flag
    const std::string t = opt->get_type_name();
    return " " + t.substr(0, t.find(':'));
  }

  std::string make_option_desc(const CLI::Option* opt) const override {
    // The help, then a line of its own: range or choices, default (or required), exclusions.
    std::string facts;
    auto add = [&facts](const std::string& f) { facts += (facts.empty() ? "" : "; ") + f; };
    if (opt->get_type_size() != 0) {
      const std::string t = opt->get_type_name();
      for (std::size_t at = t.find(':'); at != std::string::npos;) {
        const std::size_t next = t.find(':', at + 1);
        add(t.substr(at + 1, next == std::string::npos ? next : next - at - 1));
        at = next;
      }
      if (opt->get_required())
        add("required");
      else if (!opt->get_default_str().empty())
        add("default " + opt->get_default_str());
    }
    std::string excl;
    for (const CLI::Option* o : opt->get_excludes())
      excl += (excl.empty() ? "" : ", ") + o->get_name();
    if (!excl.empty())
      add("not with " + excl);
    const std::size_t width = kLineWidth - kNameColumn;
    const std::string d = wrap(opt->get_description(), width);
    return facts.empty() ? d : d + "\n" + wrap(facts, width);
  }

  std::string make_subcommand(const CLI::App* sub) const override {
    std::stringstream out;
    CLI::detail::format_help(out, sub->get_display_name(),
                             wrap(sub->get_description(), kLineWidth - kNameColumn), column_width_);
    return out.str();
  }

  std::string make_description(const CLI::App* app) const override {
    const std::string d = app->get_description();
    return d.empty() ? "" : wrap(d, kLineWidth) + "\n\n";
  }

  std::string make_footer(const CLI::App* app) const override {
    const std::string f = app->get_footer();
    return f.empty() ? "" : f + "\n";
  }
};

std::string full_name(const CLI::App& app) {
  std::string name = app.get_name();
  for (const CLI::App* p = app.get_parent(); p != nullptr; p = p->get_parent())
    name = p->get_name() + " " + name;
  return name;
}

const CLI::App& root(const CLI::App& app) {
  const CLI::App* a = &app;
  while (a->get_parent() != nullptr)
    a = a->get_parent();
  return *a;
}

}  // namespace

std::string version() {
  return std::to_string(kVersionMajor) + "." + std::to_string(kVersionMinor);
}

std::string commit() {
  return build_commit();
}

std::string version_line(const std::string& program) {
  return program + " " + version() + " (commit " + commit() + ")";
}

void configure(CLI::App& app, const std::string& exit_codes) {
  app.formatter(std::make_shared<Formatter>());
  // As the hand-written parsers did: a repeated option's last value counts.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  for (CLI::Option* o : app.get_options())  // those added before this call too
    o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.set_help_flag("-h,--help", "print this help and exit");
  if (app.get_parent() == nullptr) {
    const std::string line = version_line(app.get_name());
    app.set_version_flag("--version", line, "print the version and the commit, and exit");
  }
  const std::string footer =
      "Options take their value as --opt VALUE or --opt=VALUE.\nExit status: 0 ok; " + exit_codes +
      "; 2 usage or input error (\"" + root(app).get_name() + ": error: ...\" on stderr).";
  app.footer(wrap(footer, kLineWidth));
}

int parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return -1;
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {  // --help, --version
      return app.exit(e, std::cout, std::cerr);
    }
    // The hint names the sub-command the error is in.
    const CLI::App* sub = &app;
    while (!sub->get_subcommands().empty())
      sub = sub->get_subcommands().front();
    return usage_error(*sub, e.what());
  }
}

int fail(const std::string& program, const std::string& message) {
  std::fprintf(stderr, "%s: error: %s\n", program.c_str(), message.c_str());
  return kExitUsage;
}

int usage_error(const CLI::App& app, const std::string& message) {
  const std::string program = root(app).get_name();
  fail(program, message);
  std::fprintf(stderr, "%s: run '%s --help' for the options\n", program.c_str(),
               full_name(app).c_str());
  return kExitUsage;
}

bool parse_real(const std::string& s, double& out) {
  // Decimal only: strtod alone would also take hex, "inf", "nan" and leading blanks.
  if (s.empty() || s.find_first_not_of("0123456789+-.eE") != std::string::npos)
    return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || errno != 0 || !std::isfinite(v))
    return false;
  out = v;
  return true;
}

bool parse_whole(const std::string& s, std::uint64_t& out) {
  // Digits only: strtoull would take "-1" (as 2^64 - 1), "0x10" and "010" (octal).
  if (s.empty() || s.size() > 20 || s.find_first_not_of("0123456789") != std::string::npos)
    return false;
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size())
    return false;
  out = v;
  return true;
}

std::string format_real(double v) {
  // The shortest text that reads back as v ("10", not "1e+01"; "0.30000000000000004").
  std::string best;
  char buf[32];
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v && (best.empty() || std::strlen(buf) < best.size()))
      best = buf;
  }
  return best;
}

CLI::Validator real_in(double lo, double hi) {
  const std::string range = "[" + format_real(lo) + ", " + format_real(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& s) -> std::string {
        double v = 0.0;
        if (!parse_real(s, v))
          return "'" + s + "' is not a number";
        if (v < lo || v > hi)
          return s + " is not in " + range;
        return {};
      },
      range);
}

CLI::Validator whole_in(std::uint64_t lo, std::uint64_t hi) {
  const std::string range =
      hi == std::numeric_limits<std::uint64_t>::max()
          ? "whole number ≥ " + std::to_string(lo)
          : "whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& s) -> std::string {
        std::uint64_t v = 0;
        if (!parse_whole(s, v))
          return "'" + s + "' is not a whole number";
        if (v < lo || v > hi)
          return s + " is not a " + range;
        return {};
      },
      range);
}

CLI::Validator one_of(const std::vector<std::string>& choices) {
  std::string list;
  for (const std::string& c : choices)
    list += (list.empty() ? "" : "|") + c;
  return CLI::Validator(
      [choices, list](std::string& s) -> std::string {
        for (const std::string& c : choices) {
          if (s == c)
            return {};
        }
        return "'" + s + "' is not one of " + list;
      },
      "one of " + list);
}

CLI::Option* add_real(CLI::App& app, const std::string& name, double& value, double lo, double hi,
                      const std::string& help, const std::string& type) {
  CLI::Option* o = app.add_option_function<std::string>(
      name, [&value](const std::string& s) { parse_real(s, value); },  // checked by real_in
      help);
  o->check(real_in(lo, hi))->type_name(type)->default_str(format_real(value));
  return o;
}

CLI::Option* add_choice(CLI::App& app, const std::string& name, std::string& value,
                        const std::vector<std::string>& choices, const std::string& help,
                        const std::string& type) {
  CLI::Option* o = app.add_option(name, value, help);
  o->check(one_of(choices))->type_name(type)->default_str(value);
  return o;
}

std::string shell_quote(const std::string& word) {
  if (!word.empty() && word.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                                              "0123456789@%+=:,./_-") == std::string::npos)
    return word;
  std::string q = "'";
  for (char c : word)
    q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string shell_command(const std::vector<std::string>& words) {
  std::string s;
  for (const std::string& w : words)
    s += (s.empty() ? "" : " ") + shell_quote(w);
  return s;
}

std::vector<std::string> arguments(int argc, char** argv) {
  return std::vector<std::string>(argv, argv + argc);
}

std::string executable_path(const char* argv0) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec)
    return self.string();
  const std::string a = argv0 != nullptr ? argv0 : "";
  if (a.find('/') != std::string::npos)
    return std::filesystem::absolute(a, ec).lexically_normal().string();
  return a;  // found on PATH
}

}  // namespace ffdrive::sim::cli
