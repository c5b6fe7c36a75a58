#pragma once
// The command-line layer of the five host programs (CLI11, host only; docs/programs.md): the
// version with the build's commit, one error format, the exit codes, strict number options whose
// range and default show in --help, and the shell quoting of the command a report records.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace ffdrive::sim::cli {

// Exit codes of every host program.
inline constexpr int kExitOk = 0;
// The run ended but did not meet its goal (a fault, a failed validation; each program's --help
// says what it means there).
inline constexpr int kExitGoalMissed = 1;
// Usage or input error: a bad option, an unreadable or invalid input, an output that cannot be
// written, a CAN interface that cannot be opened.
inline constexpr int kExitUsage = 2;

std::string version();  // "0.1": the core's version (ffdrive/version.hpp)
// The commit the build was made from: a short hash, "-dirty" when tracked files differed from it,
// "unknown" outside a git checkout (cmake/commit.cmake).
std::string commit();
std::string version_line(const std::string& program);  // "PROGRAM 0.1 (commit HASH)"

// The shared conventions on a program's (or sub-command's) App: --help and --version, the last of
// a repeated option wins, every option's range and default in its help, `exit_codes` (what 0, 1
// and 2 mean for this program) as the footer.
void configure(CLI::App& app, const std::string& exit_codes);

// Parses argv. -1: go on. Otherwise the exit code: 0 after --help or --version (printed on
// stdout), 2 after a usage error ("PROGRAM: error: ..." and the hint on stderr).
int parse(CLI::App& app, int argc, char** argv);

// "PROGRAM: error: MESSAGE" on stderr; returns kExitUsage.
int fail(const std::string& program, const std::string& message);
// The same for a usage error the parser cannot see (options that need each other), with the
// hint to run APP --help; `app` is the program's or the sub-command's.
int usage_error(const CLI::App& app, const std::string& message);

// The one number parser of the programs: the whole string, decimal, finite ("2.5", "1e3";
// not "0x10", "nan", "inf", " 1", "1,5"). Whole numbers are digits only and fit in 64 bits.
bool parse_real(const std::string& s, double& out);
bool parse_whole(const std::string& s, std::uint64_t& out);
std::string format_real(double v);  // shortest "%g" text that reads back as v

// Validators (shown in --help as "[lo, hi]", "one of a|b|c").
CLI::Validator real_in(double lo, double hi);
CLI::Validator whole_in(std::uint64_t lo, std::uint64_t hi);
CLI::Validator one_of(const std::vector<std::string>& choices);

// Options bound to a variable whose value at the call is the default shown in --help.
CLI::Option* add_real(CLI::App& app, const std::string& name, double& value, double lo, double hi,
                      const std::string& help, const std::string& type = "NUM");
CLI::Option* add_choice(CLI::App& app, const std::string& name, std::string& value,
                        const std::vector<std::string>& choices, const std::string& help,
                        const std::string& type = "NAME");

template <typename T>
CLI::Option* add_whole(CLI::App& app, const std::string& name, T& value, std::uint64_t lo,
                       std::uint64_t hi, const std::string& help, const std::string& type = "N") {
  static_assert(std::is_integral_v<T>);
  if (hi > static_cast<std::uint64_t>(std::numeric_limits<T>::max()))
    hi = static_cast<std::uint64_t>(std::numeric_limits<T>::max());
  CLI::Option* o = app.add_option_function<std::string>(
      name,
      [&value](const std::string& s) {
        std::uint64_t v = 0;
        parse_whole(s, v);  // checked by whole_in
        value = static_cast<T>(v);
      },
      help);
  o->check(whole_in(lo, hi))->type_name(type)->default_str(std::to_string(value));
  return o;
}

// POSIX shell quoting: a word that needs it goes in single quotes.
std::string shell_quote(const std::string& word);
std::string shell_command(const std::vector<std::string>& words);
std::vector<std::string> arguments(int argc, char** argv);

// The program's own executable as an absolute path (argv[0] may be relative or found on PATH).
std::string executable_path(const char* argv0);

}  // namespace ffdrive::sim::cli
