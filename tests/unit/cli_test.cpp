// The host programs' command-line layer (sim/cli.hpp), progress lines (sim/progress.hpp) and run
// record (sim/run_record.hpp). The programs themselves are tested in tests/cli/.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/progress.hpp"
#include "ffdrive/sim/run_record.hpp"
#include "ffdrive/version.hpp"

namespace cli = ffdrive::sim::cli;

namespace {

// Parses `args` (without the program name) into an App made by `build`; the exit code or -1.
template <typename Build>
int parse(const std::vector<std::string>& args, Build build) {
  CLI::App app{"test", "prog"};
  build(app);
  cli::configure(app, "1 never");
  std::vector<std::string> words = {"prog"};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& w : words)
    argv.push_back(w.data());
  return cli::parse(app, static_cast<int>(argv.size()), argv.data());
}

std::string slurp(std::FILE* f) {
  std::rewind(f);
  std::string s;
  char buf[256];
  while (std::fgets(buf, sizeof buf, f) != nullptr)
    s += buf;
  return s;
}

}  // namespace

TEST(Cli, RealsAreDecimalFiniteAndWhole) {
  double v = 0.0;
  EXPECT_TRUE(cli::parse_real("2.5", v));
  EXPECT_EQ(v, 2.5);
  EXPECT_TRUE(cli::parse_real("1e3", v));
  EXPECT_EQ(v, 1000.0);
  EXPECT_TRUE(cli::parse_real("-0.25", v));
  EXPECT_EQ(v, -0.25);
  for (const char* bad : {"", " 1", "1 ", "0x10", "nan", "inf", "1,5", "1e999", "abc", "2.5kg"})
    EXPECT_FALSE(cli::parse_real(bad, v)) << bad;
}

TEST(Cli, WholeNumbersAreDigitsOnly) {
  std::uint64_t v = 0;
  EXPECT_TRUE(cli::parse_whole("010", v));  // decimal, not octal
  EXPECT_EQ(v, 10u);
  EXPECT_TRUE(cli::parse_whole("18446744073709551615", v));
  EXPECT_EQ(v, UINT64_MAX);
  for (const char* bad : {"", "-1", "+1", "0x10", "1.0", "1e3", "18446744073709551616", " 1"})
    EXPECT_FALSE(cli::parse_whole(bad, v)) << bad;
}

TEST(Cli, FormatRealIsShortAndExact) {
  EXPECT_EQ(cli::format_real(3.0), "3");
  EXPECT_EQ(cli::format_real(0.05), "0.05");
  EXPECT_EQ(cli::format_real(0.1 + 0.2), "0.30000000000000004");
}

TEST(Cli, OptionsTakeBothFormsAndCheckTheirRange) {
  double kg = 3.0;
  std::uint64_t seed = 1;
  auto build = [&](CLI::App& app) {
    cli::add_real(app, "--payload-kg", kg, 0.0, 10.0, "payload");
    cli::add_whole(app, "--seed", seed, 0, 100, "seed");
  };
  EXPECT_EQ(parse({"--payload-kg=2.5", "--seed", "7"}, build), -1);
  EXPECT_EQ(kg, 2.5);
  EXPECT_EQ(seed, 7u);
  EXPECT_EQ(parse({"--payload-kg", "4", "--payload-kg=5"}, build), -1);  // the last one counts
  EXPECT_EQ(kg, 5.0);
  EXPECT_EQ(parse({"--payload-kg=11"}, build), cli::kExitUsage);
  EXPECT_EQ(parse({"--seed=101"}, build), cli::kExitUsage);
  EXPECT_EQ(parse({"--seed=-1"}, build), cli::kExitUsage);
  EXPECT_EQ(parse({"--seed", "0x10"}, build), cli::kExitUsage);
  EXPECT_EQ(parse({"--bogus"}, build), cli::kExitUsage);
  EXPECT_EQ(parse({"--seed"}, build), cli::kExitUsage);
  EXPECT_EQ(seed, 7u);  // refused values leave the variable alone
}

TEST(Cli, HelpShowsRangeAndDefaultOfEveryOption) {
  double kg = 3.0;
  std::string method = "all";
  CLI::App app{"test", "prog"};
  cli::add_real(app, "--payload-kg", kg, 0.0, 10.0, "payload", "KG");
  cli::add_choice(app, "--method", method, {"pd", "all"}, "method", "M");
  cli::configure(app, "1 never");
  const std::string h = app.help();
  EXPECT_NE(h.find("--payload-kg KG"), std::string::npos) << h;
  EXPECT_NE(h.find("[0, 10]; default 3"), std::string::npos) << h;
  EXPECT_NE(h.find("one of pd|all; default all"), std::string::npos) << h;
  EXPECT_NE(h.find("--version"), std::string::npos) << h;
  EXPECT_NE(h.find("--opt=VALUE"), std::string::npos) << h;
  EXPECT_NE(h.find("Exit status: 0 ok; 1 never; 2 usage or input error"), std::string::npos) << h;
}

TEST(Cli, VersionLineNamesTheCoreVersionAndTheCommit) {
  EXPECT_EQ(cli::version(),
            std::to_string(ffdrive::kVersionMajor) + "." + std::to_string(ffdrive::kVersionMinor));
  const std::string c = cli::commit();
  EXPECT_FALSE(c.empty());
  EXPECT_EQ(cli::version_line("prog"), "prog " + cli::version() + " (commit " + c + ")");
}

TEST(Cli, ShellQuotingKeepsEveryWord) {
  EXPECT_EQ(cli::shell_quote("--out"), "--out");
  EXPECT_EQ(cli::shell_quote("build/report"), "build/report");
  EXPECT_EQ(cli::shell_quote("--payload-kg=2.5"), "--payload-kg=2.5");
  EXPECT_EQ(cli::shell_quote(""), "''");
  EXPECT_EQ(cli::shell_quote("my points.csv"), "'my points.csv'");
  EXPECT_EQ(cli::shell_quote("it's"), "'it'\\''s'");
  EXPECT_EQ(cli::shell_quote("$HOME"), "'$HOME'");
  EXPECT_EQ(cli::shell_command({"ffdrive-sim", "--path", "p3,p7", "a b"}),
            "ffdrive-sim --path p3,p7 'a b'");
}

TEST(Progress, WholeLinesOffATerminal) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ffdrive::sim::Progress p("complete", 1000, true, f);
    for (std::size_t k = 1; k <= 1000; ++k)
      p.update(k);
    p.finish(1000);
  }
  const std::string s = slurp(f);
  std::fclose(f);
  EXPECT_EQ(s.find('\r'), std::string::npos) << s;
  EXPECT_EQ(s,
            "  complete: tick 250 / 1000 (25 %)\n  complete: tick 500 / 1000 (50 %)\n"
            "  complete: tick 750 / 1000 (75 %)\n  complete: tick 1000 / 1000, done\n");
}

TEST(Progress, QuietPrintsNothing) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ffdrive::sim::Progress p("complete", 100, false, f);
    for (std::size_t k = 1; k <= 100; ++k)
      p.update(k);
  }
  EXPECT_EQ(slurp(f), "");
  std::fclose(f);
}

TEST(RunRecord, ManifestListsEveryFileAndStaleOutputsAreOnlyKnownOnes) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("ffdrive_cli_test_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name, std::ios::binary) << text;
  };
  write("pd.csv", "123456789");
  ffdrive::sim::RunRecord r;
  r.program = "prog";
  r.command = "prog --out 'a b'";
  ASSERT_TRUE(ffdrive::sim::add_output(r, dir.string(), "pd.csv", "csv", "pd"));
  EXPECT_EQ(r.outputs[0].file.bytes, 9u);
  EXPECT_EQ(r.outputs[0].file.crc32, 0xCBF43926u);  // the CRC-32 check value
  const std::string json = ffdrive::sim::manifest_json(r);
  EXPECT_NE(json.find("\"command\": \"prog --out 'a b'\""), std::string::npos) << json;
  EXPECT_NE(json.find("{\"name\": \"pd.csv\", \"kind\": \"csv\", \"method\": \"pd\", \"bytes\": "
                      "9, \"crc32\": \"0xcbf43926\"}"),
            std::string::npos)
      << json;
  write("manifest.json", json);
  write("gravity.csv", "x");
  write("notes.txt", "mine");
  const std::vector<std::string> stale =
      ffdrive::sim::stale_outputs(dir.string(), {"gravity.csv", "manifest.json"}, {"gravity.csv"});
  EXPECT_EQ(stale, std::vector<std::string>{"pd.csv"});  // notes.txt is not an output
  fs::remove_all(dir);
}
