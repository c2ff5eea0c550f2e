// The pdamp command line, run as a user runs it: JSON and file outputs, and bad input that must
// end with exit code 2, one line on stderr, nothing on stdout and no file written.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "tests/cli_run.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_cli_test");
  return dir.path();
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct Result {
  int rc = -1;
  std::string out, err;
};

// Runs `pdamp ARGS...` with stdout and stderr captured.
Result pdamp(const std::vector<std::string>& args) {
  static int n = 0;
  const fs::path out = scratch() / ("out" + std::to_string(n) + ".txt");
  const fs::path err = scratch() / ("err" + std::to_string(n++) + ".txt");
  std::string cmd = quoted(PDAMP_BINARY);
  for (const std::string& a : args) cmd.append(" ").append(quoted(a));
  cmd.append(" >")
      .append(quoted(out.string()))
      .append(" 2>")
      .append(quoted(err.string()))
      .append(" </dev/null");
  const int status = std::system(cmd.c_str());
  Result r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::string design(const std::string& name) {
  return (fs::path(PDAMP_SOURCE_DIR) / "designs" / name).string();
}

// quickstart, cut to a run well under a second.
std::vector<std::string> quick(const std::string& command, std::vector<std::string> more = {}) {
  std::vector<std::string> a = {command,     design("quickstart.json"),
                                "--set",     "simulation.periods=6",
                                "--set",     "simulation.transient_periods=2",
                                "--set",     "simulation.replicates=1",
                                "--threads", "1"};
  a.insert(a.end(), more.begin(), more.end());
  return a;
}

bool finite_number(const json& v) {
  return v.is_number() && std::isfinite(v.get<double>());
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string l; std::getline(ss, l);) out.push_back(l);
  return out;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string f; std::getline(ss, f, sep);) out.push_back(f);
  return out;
}

// Files in the scratch directory, to prove a failed command left nothing behind (no temporaries).
std::vector<std::string> scratch_files() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(scratch())) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

TEST(Cli, SimulateJson) {
  const Result r = pdamp(quick("simulate", {"--json"}));
  ASSERT_EQ(r.rc, 0) << r.err;
  const json j = json::parse(r.out);
  for (const char* k : {"sigma_x", "sigma_x0", "ratio", "eme", "energy_balance_error", "frequency_hz"})
    EXPECT_TRUE(finite_number(j.at(k))) << k;
  EXPECT_GT(j["sigma_x"].get<double>(), 0);
  EXPECT_GT(j["sigma_x0"].get<double>(), 0);
  EXPECT_NEAR(j["ratio"].get<double>(), j["sigma_x"].get<double>() / j["sigma_x0"].get<double>(), 1e-12);
  const json& imp = j.at("impacts");
  for (const char* k : {"useful", "harmful", "total"}) ASSERT_TRUE(imp.at(k).is_number_integer()) << k;
  EXPECT_LE(imp["useful"].get<long>() + imp["harmful"].get<long>(), imp["total"].get<long>());
  EXPECT_EQ(j["replicates"], 1);
  EXPECT_EQ(j["design"], "quickstart");
}

TEST(Cli, VersionHelpAndUnknownCommands) {
  const Result v = pdamp({"--version"});
  EXPECT_EQ(v.rc, 0);
  EXPECT_EQ(v.out, std::string("pdamp ") + PDAMP_VERSION + "\n");
  const Result h = pdamp({"help", "sweep"});
  EXPECT_EQ(h.rc, 0);
  EXPECT_NE(h.out.find("--points"), std::string::npos) << h.out;
  const Result all = pdamp({"help"});
  EXPECT_EQ(all.rc, 0);
  for (const char* c : {"simulate", "sweep", "optimize", "trade", "scan", "study", "bench"})
    EXPECT_NE(all.out.find(c), std::string::npos) << c;
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"frobnicate"}, std::vector<std::string>{"help", "frobnicate"}}) {
    const Result u = pdamp(args);
    EXPECT_EQ(u.rc, 2);
    EXPECT_NE(u.err.find("unknown command \"frobnicate\""), std::string::npos) << u.err;
    EXPECT_NE(u.err.find("optimize"), std::string::npos) << "the commands are listed: " << u.err;
  }
  const Result none = pdamp({});
  EXPECT_EQ(none.rc, 2);
  EXPECT_NE(none.err.find("a command is required"), std::string::npos) << none.err;
  // Every JSON answer says which version produced it.
  const Result j = pdamp(quick("simulate", {"--json"}));
  ASSERT_EQ(j.rc, 0) << j.err;
  EXPECT_EQ(json::parse(j.out).at("pdamp_version"), PDAMP_VERSION);
}

// pdamp init writes a design the reader takes, by its rules: d from the mass ratio, the gap at
// 3 sigma_x0, a contact of 1/200 of the natural period; it replaces no file unasked.
TEST(Cli, InitWritesAValidDesignByItsRules) {
  const fs::path out = scratch() / "init-floor.json";
  fs::remove(out);
  const std::vector<std::string> args = {
      "init",        out.string(), "--frequency",  "5",    "--mass",  "200", "--damping", "0.02",
      "--amplitude", "1e-3",       "--mass-ratio", "0.02", "--count", "4"};
  const Result r = pdamp(args);
  ASSERT_EQ(r.rc, 0) << r.err;
  const json j = json::parse(slurp(out));
  const double d = j["particles"]["diameter"].get<double>(), rho = j["particles"]["density"].get<double>();
  const double m = rho * std::numbers::pi / 6 * d * d * d;
  EXPECT_NEAR(4 * m / 200, 0.02, 0.02 * 1e-3 * 4);  // the mass ratio, to the 4 digits d is written with
  const double s0 = 1e-3 / (2 * 0.02 * std::sqrt(2.0));
  EXPECT_NEAR(j["container"]["length"].get<double>() - d, 3 * s0, 1e-3 * 3 * s0 + 1e-4);
  const double k = j["contact"]["wall_stiffness"].get<double>();
  EXPECT_NEAR(std::numbers::pi * std::sqrt(m / k), 1.0 / (200 * 5), 1e-3 / (200 * 5));
  const Result sim =
      pdamp({"simulate", out.string(), "--set", "simulation.periods=6", "--set",
             "simulation.transient_periods=2", "--set", "simulation.settle_periods=0", "--json"});
  ASSERT_EQ(sim.rc, 0) << sim.err;
  const std::string before = slurp(out);
  const Result again = pdamp(args);
  EXPECT_EQ(again.rc, 2);
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_EQ(slurp(out), before);
  std::vector<std::string> cheese = args;
  cheese[1] = (scratch() / "init-cheese.json").string();
  cheese.insert(cheese.end(), {"--material", "cheese"});
  const Result bad = pdamp(cheese);
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.err.find("cheese"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(cheese[1]));
}

TEST(Cli, SimulateIsReproducibleAndTheSeedMatters) {
  const Result a = pdamp(quick("simulate", {"--json", "--seed", "7"}));
  const Result b = pdamp(quick("simulate", {"--json", "--seed", "7"}));
  const Result c = pdamp(quick("simulate", {"--json", "--seed", "8"}));
  ASSERT_EQ(a.rc, 0) << a.err;
  ASSERT_EQ(b.rc, 0) << b.err;
  ASSERT_EQ(c.rc, 0) << c.err;
  const json ja = json::parse(a.out), jb = json::parse(b.out), jc = json::parse(c.out);
  EXPECT_EQ(ja["sigma_x"], jb["sigma_x"]);
  EXPECT_EQ(ja["seeds"], jb["seeds"]);
  EXPECT_NE(ja["seeds"], jc["seeds"]);
}

TEST(Cli, SimulateTextMentionsTheNumbers) {
  const Result r = pdamp(quick("simulate"));
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char* w : {"sigma_x", "sigma_x0", "ratio", "EME", "impacts", "reproduce: pdamp simulate"})
    EXPECT_NE(r.out.find(w), std::string::npos) << w;
}

TEST(Cli, SweepJsonAndCsv) {
  const fs::path csv = scratch() / "sweep.csv";
  const Result r = pdamp(quick("sweep", {"--json", "--points", "3", "--csv", csv.string()}));
  ASSERT_EQ(r.rc, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(finite_number(j.at("ratio")));
  ASSERT_EQ(j.at("points").size(), 3u);
  double last = 0;
  for (const json& p : j["points"]) {
    for (const char* k : {"frequency_hz", "sigma_x", "sigma_x0", "ratio"})
      EXPECT_TRUE(finite_number(p.at(k))) << k;
    const double f = p["frequency_hz"].get<double>();
    EXPECT_GT(f, last);
    EXPECT_GE(f, 0.8 * 11.4 - 1e-9);
    EXPECT_LE(f, 1.2 * 11.4 + 1e-9);
    last = f;
  }
  const auto rows = lines(slurp(csv));
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], "frequency_hz,sigma_x_m,sigma_x_stderr_m,sigma_x0_m,ratio,eme,useful,harmful,total");
  for (size_t i = 1; i < rows.size(); ++i) {
    const auto f = split(rows[i], ',');
    ASSERT_EQ(f.size(), 9u) << rows[i];
    EXPECT_NEAR(std::stod(f[0]), j["points"][i - 1]["frequency_hz"].get<double>(), 1e-6);
  }
  fs::remove(csv);
}

TEST(Cli, NoExcitationMeansNoRatio) {
  // sigma_x0 = 0: R is undefined, and must not be reported as 0 (a perfect damper).
  const Result r = pdamp(quick("sweep", {"--json", "--points", "1", "--set", "excitation.amplitude=0"}));
  ASSERT_EQ(r.rc, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(j["ratio"].is_null());
  EXPECT_TRUE(j["points"][0]["ratio"].is_null());
}

TEST(Cli, TraceAndDumpFiles) {
  const fs::path trace = scratch() / "trace.csv", dump = scratch() / "run.dump";
  const Result r =
      pdamp(quick("simulate", {"--trace", trace.string(), "--dump", dump.string(), "--dump-every", "5000"}));
  ASSERT_EQ(r.rc, 0) << r.err;

  const auto t = lines(slurp(trace));
  ASSERT_GT(t.size(), 100u);
  EXPECT_EQ(t[0], "t,x,u,F_x");
  double prev = -1;
  for (size_t i = 1; i < t.size(); ++i) {
    const auto f = split(t[i], ',');
    ASSERT_EQ(f.size(), 4u) << t[i];
    for (const auto& x : f) EXPECT_TRUE(std::isfinite(std::stod(x))) << t[i];
    EXPECT_GT(std::stod(f[0]), prev);
    prev = std::stod(f[0]);
  }

  // LAMMPS text dump: TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS (3 lines), ATOMS header, one row per particle.
  const auto d = lines(slurp(dump));
  ASSERT_GE(d.size(), 13u);
  EXPECT_EQ(d[0], "ITEM: TIMESTEP");
  EXPECT_EQ(d[2], "ITEM: NUMBER OF ATOMS");
  EXPECT_EQ(d[3], "4");
  EXPECT_EQ(d[4].rfind("ITEM: BOX BOUNDS", 0), 0u);
  EXPECT_EQ(d[8], "ITEM: ATOMS id type x y z vx vy vz radius");
  const size_t frame = 9 + 4;
  EXPECT_EQ(d.size() % frame, 0u);
  for (size_t i = 9; i < 13; ++i) {
    const auto f = split(d[i], ' ');
    ASSERT_EQ(f.size(), 9u) << d[i];
    EXPECT_EQ(std::stoi(f[0]), static_cast<int>(i - 8));
    EXPECT_NEAR(std::stod(f[8]), 0.5 * 0.0073, 1e-9);
  }
  for (size_t k = 0; k < d.size(); k += frame) EXPECT_EQ(d[k], "ITEM: TIMESTEP") << k;
  fs::remove(trace);
  fs::remove(dump);
}

// Every bad command: exit 2, one line on stderr starting "pdamp: " and containing `says`, no stdout.
void expect_refused(const std::vector<std::string>& args, const std::string& says) {
  const auto before = scratch_files();
  const Result r = pdamp(args);
  std::string shown;
  for (const auto& a : args) shown += a + " ";
  EXPECT_EQ(r.rc, 2) << shown << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << shown << "\n" << r.out;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << shown << "\n" << r.err;
  EXPECT_EQ(r.err.rfind("pdamp: ", 0), 0u) << shown << "\n" << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos) << shown << "\nexpected: " << says << "\ngot: " << r.err;
  EXPECT_EQ(scratch_files(), before) << shown << ": left a file behind";
}

TEST(Cli, BadDesignPath) {
  const std::string missing = (scratch() / "missing.json").string();
  expect_refused({"simulate", missing}, missing + ": no such design file");
  expect_refused({"simulate", scratch().string()}, "is a directory, not a design file");
  expect_refused({"sweep", missing}, "no such design file");
}

TEST(Cli, BadDesignContent) {
  const fs::path bad = scratch() / "bad-design.json";
  std::string text = slurp(design("quickstart.json"));
  text.replace(text.find("\"count\": 4"), 10, "\"count\": -4");
  std::ofstream(bad) << text;
  expect_refused({"simulate", bad.string()}, bad.string() + ": particles.count: must be an integer in");
  std::ofstream(bad) << "{ not json";
  expect_refused({"sweep", bad.string()}, bad.string() + ": not valid JSON");
  // Filling 0.49 passes validation, but a column 1.1 d wide holds one particle per layer, and
  // 16 layers are not 19: the placement refuses it when the run is set up, naming the file.
  json j = json::parse(slurp(design("quickstart.json")));
  j["container"] = {{"length", 0.0066}, {"width", 0.0066}, {"height", 0.1}};
  j["particles"]["count"] = 19;
  j["particles"]["diameter"] = 0.006;
  std::ofstream(bad) << j.dump();
  expect_refused({"simulate", bad.string()}, bad.string() + ": particles.count: 19 particles");
  fs::remove(bad);
}

TEST(Cli, BadSetOverrides) {
  expect_refused(quick("simulate", {"--set", "particles.cout=8"}),
                 "quickstart.json: particles.cout: unknown key (did you mean \"count\"?) (got 8) [set by "
                 "--set particles.cout]");
  expect_refused(quick("simulate", {"--set", "particles.count"}), "--set: expected PATH=VALUE");
  expect_refused(quick("simulate", {"--set", "particles..count=3"}), "--set: malformed path");
  expect_refused(quick("simulate", {"--set", "contact.restitution=2"}),
                 "contact.restitution: must be in (0, 1]");
  expect_refused(quick("sweep", {"--set", "excitation.band=[12,10]"}),
                 "excitation.band: must satisfy f_lo < f_hi");
}

TEST(Cli, BadFrequency) {
  expect_refused(quick("simulate", {"--frequency", "0"}),
                 "--frequency: must be a positive frequency in Hz (got 0)");
  expect_refused(quick("simulate", {"--frequency", "-1"}),
                 "--frequency: must be a positive frequency in Hz (got -1)");
  expect_refused(quick("simulate", {"--frequency", "nan"}), "--frequency:");
  expect_refused(quick("simulate", {"--frequency", "inf"}), "--frequency:");
  expect_refused(quick("simulate", {"--frequency", "100"}), "--frequency: must lie in the design's band");
  expect_refused(quick("simulate", {"--frequency", "abc"}), "--frequency");
}

TEST(Cli, BadCounts) {
  expect_refused(quick("sweep", {"--points", "0"}), "--points: must be in [1, 10000] (got 0)");
  expect_refused(quick("sweep", {"--points", "-3"}), "--points");
  expect_refused(quick("simulate", {"--seed", "-1"}), "--seed");
  expect_refused(quick("simulate", {"--threads", "-1"}), "--threads");
  expect_refused(quick("simulate", {"--trace-every", "0"}), "--trace-every");
}

TEST(Cli, UnwritableOutputsWriteNothing) {
  expect_refused(quick("sweep", {"--points", "3", "--csv", "/nonexistent/x.csv"}),
                 "--csv: /nonexistent/x.csv: directory /nonexistent does not exist");
  expect_refused(quick("sweep", {"--points", "3", "--csv", scratch().string()}), "--csv:");
  expect_refused(quick("simulate", {"--trace", "/nonexistent/t.csv"}), "--trace: /nonexistent/t.csv");
  expect_refused(quick("simulate", {"--dump", "/nonexistent/d.dump"}), "--dump: /nonexistent/d.dump");
  // A good trace path with a bad dump path: the trace must not be created either.
  const fs::path trace = scratch() / "never.csv";
  expect_refused(quick("simulate", {"--trace", trace.string(), "--dump", "/nonexistent/d.dump"}), "--dump:");
  EXPECT_FALSE(fs::exists(trace));
  // A bad frequency is found before any output is opened.
  expect_refused(quick("simulate", {"--trace", trace.string(), "--frequency", "0"}), "--frequency");
  EXPECT_FALSE(fs::exists(trace));
  // Two outputs on one file, or an output over the design file.
  expect_refused(quick("simulate", {"--trace", trace.string(), "--dump", trace.string()}),
                 "--dump: " + trace.string() + ": is also the --trace file");
  EXPECT_FALSE(fs::exists(trace));
  const fs::path own = scratch() / "own-design.json";
  fs::copy_file(design("quickstart.json"), own);
  const std::string before = slurp(own);
  expect_refused({"sweep", own.string(), "--points", "1", "--csv", own.string()}, "is the design file");
  EXPECT_EQ(slurp(own), before);
  fs::remove(own);
  const fs::path csv = scratch() / "never.csv";
  expect_refused(quick("sweep", {"--csv", csv.string(), "--points", "0"}), "--points");
  EXPECT_FALSE(fs::exists(csv));
}

TEST(Cli, VtkFolderRefusals) {
  // --vtk names a folder: absent or empty, never one with files, a file, or one that would hold
  // another output of the run. (tests/app/vtk_test.py reads a run's frames back with VTK.)
  expect_refused(quick("simulate", {"--vtk", "/nonexistent/frames"}),
                 "--vtk: /nonexistent/frames: directory /nonexistent does not exist");
  const fs::path file = scratch() / "a-file.txt", full = scratch() / "full", frames = scratch() / "frames";
  std::ofstream(file) << "x";
  fs::create_directory(full);
  std::ofstream(full / "kept.txt") << "kept";
  expect_refused(quick("simulate", {"--vtk", file.string()}),
                 "--vtk: " + file.string() + ": exists and is not a folder");
  expect_refused(quick("simulate", {"--vtk", full.string()}),
                 "--vtk: " + full.string() + ": is a folder with files");
  EXPECT_EQ(slurp(full / "kept.txt"), "kept");
  fs::create_directory(frames);
  expect_refused(quick("simulate", {"--vtk", frames.string(), "--dump", (frames / "run.dump").string()}),
                 "would hold the --dump file");
  EXPECT_TRUE(fs::is_empty(frames));
  fs::remove_all(full);
  fs::remove(file);
  // An empty folder is taken and filled.
  const Result r = pdamp(quick("simulate", {"--vtk", frames.string() + "/", "--vtk-every", "5000"}));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_TRUE(fs::exists(frames / "particles.pvd"));
  EXPECT_TRUE(fs::exists(frames / "container_000000.vtp"));
  fs::remove_all(frames);
  expect_refused(quick("simulate", {"--vtk-every", "0", "--vtk", frames.string()}), "--vtk-every");
}

TEST(Cli, UnknownSubcommandOrOption) {
  const Result r = pdamp({"simulatee", design("quickstart.json")});
  EXPECT_EQ(r.rc, 2);
  EXPECT_TRUE(r.out.empty());
  expect_refused(quick("simulate", {"--no-such-option"}), "--no-such-option");
}

// Every shipped design runs a short simulate with finite numbers. The heavy designs get a
// fraction of a period (a few hundred particle-periods in all, about 3 s each), enough to place
// the particles, set up the model, impact and report; a full run takes minutes.
std::vector<std::string> shipped_designs() {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(fs::path(PDAMP_SOURCE_DIR) / "designs"))
    if (e.path().extension() == ".json") files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(Cli, ShipsTheDesignsItTests) {
  EXPECT_GE(shipped_designs().size(), 5u);
}

class ShippedDesign : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedDesign, SimulatesBrieflyWithFiniteNumbers) {
  const fs::path f = fs::path(PDAMP_SOURCE_DIR) / "designs" / GetParam();
  const json dj = json::parse(slurp(f));
  const int particles = dj["particles"]["count"].get<int>() * dj["container"].value("units", 1);
  const double periods = std::min(3.0, 300.0 / std::max(particles, 1));
  const Result r = pdamp({"simulate", f.string(), "--json", "--threads", "1", "--set",
                          "simulation.periods=" + std::to_string(periods), "--set",
                          "simulation.transient_periods=" + std::to_string(periods / 3), "--set",
                          "simulation.replicates=1"});
  ASSERT_EQ(r.rc, 0) << r.err;
  const json j = json::parse(r.out);
  for (const char* k :
       {"sigma_x", "sigma_x0", "ratio", "eme", "energy_balance_error", "mass_ratio", "filling_ratio"})
    EXPECT_TRUE(finite_number(j.at(k))) << k;
  EXPECT_GT(j["sigma_x"].get<double>(), 0);
  EXPECT_EQ(j["particles"], particles);
  EXPECT_GT(j["impacts"]["total"].get<long>(), 0);
}

INSTANTIATE_TEST_SUITE_P(Designs, ShippedDesign, ::testing::ValuesIn(shipped_designs()),
                         [](const ::testing::TestParamInfo<std::string>& i) {
                           std::string n = fs::path(i.param).stem().string();
                           std::replace_if(
                               n.begin(), n.end(),
                               [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
                           return n;
                         });

}  // namespace

namespace {

TEST(Cli, OutputConventions) {
  const std::string qs = (fs::path(PDAMP_SOURCE_DIR) / "designs" / "quickstart.json").string();
  // A range error of an option in the reader's wording, and nothing else on stderr.
  const Result bad = pdamp({"sweep", qs, "--threads", "5000"});
  EXPECT_EQ(bad.rc, 2);
  EXPECT_EQ(bad.err, "pdamp: --threads: must be in [0, 4096] (got 5000)\n");
  // A sweep with --csv: the reproduce line names the CSV, the output says it was written, and
  // the header carries units.
  const std::string csv = (scratch() / "conventions.csv").string();
  const std::vector<std::string> shortrun = {"--set", "simulation.periods=6",
                                             "--set", "simulation.transient_periods=2",
                                             "--set", "simulation.settle_periods=0"};
  std::vector<std::string> sweep = {"sweep", qs, "--points", "2", "--csv", csv};
  sweep.insert(sweep.end(), shortrun.begin(), shortrun.end());
  const Result s = pdamp(sweep);
  ASSERT_EQ(s.rc, 0) << s.err;
  EXPECT_NE(s.out.find(fmt::format("--points 2 --csv '{}'", csv)), std::string::npos) << s.out;
  EXPECT_NE(s.out.find(fmt::format("  wrote {}\n", csv)), std::string::npos) << s.out;
  EXPECT_EQ(lines(slurp(csv))[0].rfind("frequency_hz,sigma_x_m,", 0), 0u);
  // quickstart's two replicates and a moving bare structure: R is defined, and said so only.
  EXPECT_NE(s.out.find("R = max sigma_x / max sigma_x0 ="), std::string::npos) << s.out;
  EXPECT_EQ(s.out.find("R undefined"), std::string::npos) << s.out;
  fs::remove(csv);
  // A study says what it wrote, and its length, diameter and density columns carry units.
  std::vector<std::string> study = {"study", qs, "--vary", "particles.count=1:2:2", "--csv", csv};
  study.insert(study.end(), shortrun.begin(), shortrun.end());
  const Result st = pdamp(study);
  ASSERT_EQ(st.rc, 0) << st.err;
  EXPECT_NE(st.out.find(fmt::format("  wrote {}\n", csv)), std::string::npos) << st.out;
  EXPECT_NE(st.out.find(fmt::format("--csv '{}'", csv)), std::string::npos) << st.out;
  const std::string header = lines(slurp(csv))[0];
  for (const char* c : {",length_m,", ",diameter_m,", ",density_kg_m3,", ",sigma_x0_max_m,"})
    EXPECT_NE(header.find(c), std::string::npos) << c << " in " << header;
  fs::remove(csv);
}

// A design whose seeds fall into two states: the quick start with two 9.2 mm balls in a 45 mm
// container at 11.263 Hz, the N = 2 candidate its optimisation confirmed at R 0.3665 +- 0.0733.
// Of 8 seeds, 2 settle into a steady high-energy impact regime (sigma_x 4.3 mm, batch errors of
// a few micrometres) and 6 do not (2.0 to 2.9 mm); simulate gives both states with their shares
// instead of the mean alone.
TEST(Cli, SeedsThatFallIntoTwoStatesAreGivenAsStates) {
  const std::string qs = (fs::path(PDAMP_SOURCE_DIR) / "designs" / "quickstart.json").string();
  const Result r = pdamp({"simulate", qs, "--frequency", "11.263", "--set", "particles.count=2", "--set",
                          "particles.diameter=0.009197", "--set", "container.length=0.045", "--set",
                          "simulation.replicates=8", "--json"});
  ASSERT_EQ(r.rc, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& st = j.at("states");
  ASSERT_TRUE(st.at("split").get<bool>()) << st.dump();
  ASSERT_EQ(st.at("groups").size(), 2u);
  const nlohmann::json &lo = st["groups"][0], &hi = st["groups"][1];
  EXPECT_EQ(lo.at("seeds").size() + hi.at("seeds").size(), 8u);
  EXPECT_GE(hi.at("seeds").size(), 1u);
  EXPECT_GT(hi.at("sigma_x").get<double>(), 1.4 * lo.at("sigma_x").get<double>());
  // The mean lies between the states and describes neither.
  EXPECT_GT(j.at("sigma_x").get<double>(), lo.at("sigma_x").get<double>());
  EXPECT_LT(j.at("sigma_x").get<double>(), hi.at("sigma_x").get<double>());
  // The text says so too.
  const Result t = pdamp({"simulate", qs, "--frequency", "11.263", "--set", "particles.count=2", "--set",
                          "particles.diameter=0.009197", "--set", "container.length=0.045", "--set",
                          "simulation.replicates=8"});
  EXPECT_NE(t.out.find("STATES    the seeds fall into two states"), std::string::npos) << t.out;
  // The quick start's own design (4 balls, 2 seeds) is one state.
  const Result one = pdamp({"simulate", qs, "--json"});
  ASSERT_EQ(one.rc, 0) << one.err;
  EXPECT_FALSE(nlohmann::json::parse(one.out).at("states").at("split").get<bool>());
}

}  // namespace
