// The design file (sim/design.*): strict validation with one-line messages that name the file,
// the JSON path and the value; --set overrides; the shipped designs and their derived numbers.
#include "sim/design.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "sim/suggest.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A valid design, small enough to read at a glance; each bad case below changes one thing.
constexpr const char* kGood = R"({
  "name": "good",
  "description": "test design",
  "structure":  { "mass": 0.5, "natural_frequency": 10.0, "damping_ratio": 0.01 },
  "excitation": { "amplitude": 1.0e-4, "band": [8.0, 12.0] },
  "container":  { "length": 0.03, "width": 0.03, "height": 0.03 },
  "particles":  { "count": 4, "diameter": 0.006, "density": 7800 },
  "contact":    { "restitution": 0.75, "friction": 0.1, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
  "gravity": 9.81,
  "simulation": { "periods": 20, "transient_periods": 5, "seed": 1, "replicates": 1 }
})";

// A scratch directory per test process, removed at exit.
const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_design_test");
  return dir.path();
}

std::string write_file(const std::string& name, const std::string& text) {
  const fs::path p = scratch() / name;
  std::ofstream(p) << text;
  return p.string();
}

// The message load_design gives for this file text, or "" when it loads.
std::string load_error(const std::string& text, const std::vector<Override>& ov = {},
                       const std::string& name = "bad.json") {
  const std::string path = write_file(name, text);
  try {
    load_design(path, ov);
  } catch (const DesignError& e) {
    return e.what();
  }
  return "";
}

fs::path designs_dir() {
  return fs::path(PDAMP_SOURCE_DIR) / "designs";
}

// --- every kind of bad design, one at a time ---------------------------------------------

struct BadCase {
  const char* label;
  const char* path;     // JSON path to change ("" for the root), dotted
  const char* value;    // new value as JSON text; nullptr: remove the key
  const char* where;    // JSON path the message must name
  const char* shown;    // value the message must show ("" when there is none, e.g. a missing key)
  const char* problem;  // words the message must contain
};

void PrintTo(const BadCase& c, std::ostream* os) {
  *os << c.label;
}

json::json_pointer pointer(const std::string& dotted) {
  std::string p;
  size_t i = 0;
  while (i <= dotted.size() && !dotted.empty()) {
    size_t dot = dotted.find('.', i);
    if (dot == std::string::npos) dot = dotted.size();
    p.append("/").append(dotted, i, dot - i);
    i = dot + 1;
  }
  return json::json_pointer(p);
}

std::string mutated(const BadCase& c) {
  json j = json::parse(kGood);
  const json::json_pointer ptr = pointer(c.path);
  if (c.value == nullptr) {
    j.at(ptr.parent_pointer()).erase(ptr.back());
  } else {
    j[ptr] = json::parse(c.value);
  }
  return j.dump(2);
}

class BadDesign : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadDesign, IsRejectedWithOneLineNamingFilePathAndValue) {
  const BadCase& c = GetParam();
  const std::string file = (scratch() / (std::string(c.label) + ".json")).string();
  const std::string msg = load_error(mutated(c), {}, std::string(c.label) + ".json");
  ASSERT_FALSE(msg.empty()) << c.label << ": accepted";
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  EXPECT_EQ(msg.rfind(file + ": " + c.where + ": ", 0), 0u) << msg;
  if (*c.shown) {
    EXPECT_NE(msg.find(std::string("(got ").append(c.shown).append(")")), std::string::npos) << msg;
  }
  EXPECT_NE(msg.find(c.problem), std::string::npos) << msg;
}

const BadCase kBadCases[] = {
    // Unknown keys, anywhere.
    {"unknown_root_key", "colour", R"("red")", "colour", R"("red")", "unknown key"},
    {"unknown_nested_key", "particles.cout", "8", "particles.cout", "8", "unknown key"},
    {"unknown_section", "solver", "{}", "solver", "{}", "unknown key"},
    {"cylinder_key_in_box", "container.diameter", "0.03", "container.diameter", "0.03", "cylinder"},
    // Missing required keys and sections.
    {"missing_mass", "structure.mass", nullptr, "structure.mass", "", "required key is missing"},
    {"missing_frequency", "structure.natural_frequency", nullptr, "structure.natural_frequency", "",
     "required key is missing"},
    {"missing_contact", "contact", nullptr, "contact", "", "required key is missing"},
    {"missing_stiffness", "contact.wall_stiffness", nullptr, "contact.wall_stiffness", "",
     "required key is missing"},
    {"missing_count", "particles.count", nullptr, "particles.count", "", "required key is missing"},
    {"missing_height", "container.height", nullptr, "container.height", "", "required key is missing"},
    // Wrong types.
    {"mass_is_text", "structure.mass", R"("heavy")", "structure.mass", R"("heavy")", "must be a number"},
    {"count_is_text", "particles.count", R"("many")", "particles.count", R"("many")", "must be an integer"},
    {"count_is_bool", "particles.count", "true", "particles.count", "true", "must be an integer"},
    {"fixed_is_number", "structure.fixed", "1", "structure.fixed", "1", "must be true or false"},
    {"name_is_number", "name", "5", "name", "5", "must be a string"},
    {"section_is_array", "particles", "[1, 2]", "particles", "[1,2]", "must be a JSON object"},
    {"band_is_number", "excitation.band", "10", "excitation.band", "10", "must be [f_lo, f_hi]"},
    {"band_of_text", "excitation.band", R"(["a", 12])", "excitation.band[0]", R"("a")",
     "must be a frequency"},
    {"shape_unknown", "container.shape", R"("sphere")", "container.shape", R"("sphere")",
     "\"box\" or \"cylinder\""},
    {"integrator_unknown", "simulation.integrator", R"("euler")", "simulation.integrator", R"("euler")",
     "\"verlet\" or \"rk4\""},
    {"start_unknown", "simulation.start", R"("moving")", "simulation.start", R"("moving")",
     "\"rest\" or \"orbit\""},
    {"orbit_damping_negative", "simulation.orbit_damping_ratio", "-0.1", "simulation.orbit_damping_ratio",
     "-0.1", "must be in [0, 10]"},
    {"orbit_damping_from_rest", "simulation.orbit_damping_ratio", "0.01", "simulation.orbit_damping_ratio",
     "0.01", "needs simulation.start = \"orbit\""},
    // NaN-like values: JSON has no NaN, so they arrive as text.
    {"mass_nan_text", "structure.mass", R"("NaN")", "structure.mass", R"("NaN")", "must be a number"},
    {"amplitude_inf_text", "excitation.amplitude", R"("inf")", "excitation.amplitude", R"("inf")",
     "must be a number"},
    {"mass_null", "structure.mass", "null", "structure.mass", "null", "must be a number"},
    // Non-physical values.
    {"negative_mass", "structure.mass", "-1", "structure.mass", "-1", "must be positive"},
    {"zero_mass", "structure.mass", "0", "structure.mass", "0", "must be positive"},
    {"zero_frequency", "structure.natural_frequency", "0", "structure.natural_frequency", "0",
     "must be positive"},
    {"damping_above_one", "structure.damping_ratio", "1.5", "structure.damping_ratio", "1.5",
     "must be in [0, 1]"},
    {"negative_damping", "structure.damping_ratio", "-0.01", "structure.damping_ratio", "-0.01",
     "must be in [0, 1]"},
    {"zero_damping_at_resonance", "structure.damping_ratio", "0", "structure.damping_ratio", "", "infinite"},
    {"negative_amplitude", "excitation.amplitude", "-1e-4", "excitation.amplitude", "-0.0001",
     "must not be negative"},
    {"restitution_zero", "contact.restitution", "0", "contact.restitution", "0", "must be in (0, 1]"},
    {"restitution_above_one", "contact.restitution", "1.5", "contact.restitution", "1.5",
     "must be in (0, 1]"},
    {"restitution_negative", "contact.restitution", "-0.5", "contact.restitution", "-0.5",
     "must be in (0, 1]"},
    {"wall_restitution_above_one", "contact.wall_restitution", "1.01", "contact.wall_restitution", "1.01",
     "must be in (0, 1]"},
    {"friction_negative", "contact.friction", "-0.1", "contact.friction", "-0.1", "must be in [0, 10]"},
    {"particle_friction_absurd", "contact.particle_friction", "11", "contact.particle_friction", "11",
     "must be in [0, 10]"},
    {"stiffness_zero", "contact.particle_stiffness", "0", "contact.particle_stiffness", "0",
     "must be positive"},
    {"density_negative", "particles.density", "-7800", "particles.density", "-7800", "must be positive"},
    {"diameter_zero", "particles.diameter", "0", "particles.diameter", "0", "must be positive"},
    {"length_negative", "container.length", "-0.03", "container.length", "-0.03", "must be positive"},
    {"gravity_negative", "gravity", "-9.81", "gravity", "-9.81", "must be in [0, 1000]"},
    // Particles that cannot fit.
    {"particle_wider_than_box", "particles.diameter", "0.04", "particles.diameter", "0.04",
     "less than container.length"},
    {"particle_taller_than_box", "container.height", "0.005", "particles.diameter", "0.006",
     "less than container.height"},
    {"too_many_to_place", "particles.count", "150", "particles.count", "150", "at most 0.50 can be placed"},
    // Empty or inverted bands.
    {"band_inverted", "excitation.band", "[12, 8]", "excitation.band", "[12,8]", "f_lo < f_hi"},
    {"band_empty", "excitation.band", "[10, 10]", "excitation.band", "[10,10]", "f_lo < f_hi"},
    {"band_no_entries", "excitation.band", "[]", "excitation.band", "[]", "must be [f_lo, f_hi]"},
    {"band_three_entries", "excitation.band", "[8, 10, 12]", "excitation.band", "[8,10,12]",
     "must be [f_lo, f_hi]"},
    {"band_zero_low", "excitation.band", "[0, 12]", "excitation.band[0]", "0", "positive frequency"},
    {"band_negative_high", "excitation.band", "[8, -12]", "excitation.band[1]", "-12", "positive frequency"},
    // Absurd counts, and integers that are not integers.
    {"count_negative", "particles.count", "-1", "particles.count", "-1",
     "must be an integer in [0, 1000000]"},
    {"count_fraction", "particles.count", "2.5", "particles.count", "2.5", "must be an integer"},
    {"count_huge_float", "particles.count", "1e20", "particles.count", "1e+20",
     "must be an integer in [0, 1000000]"},
    {"count_beyond_int64", "particles.count", "18446744073709551615", "particles.count",
     "18446744073709551615", "must be an integer in [0, 1000000]"},
    {"count_beyond_uint64", "particles.count", "18446744073709551616", "particles.count", "",
     "must be an integer in"},
    {"count_too_many", "particles.count", "2000000", "particles.count", "2000000",
     "must be an integer in [0, 1000000]"},
    {"units_zero", "container.units", "0", "container.units", "0", "must be an integer in [1, 10000]"},
    {"replicates_zero", "simulation.replicates", "0", "simulation.replicates", "0",
     "must be an integer in [1, 10000]"},
    {"points_zero", "simulation.points", "0", "simulation.points", "0", "must be an integer in [1, 10000]"},
    {"batches_one", "simulation.batches", "1", "simulation.batches", "1", "must be an integer in [2, 10000]"},
    {"seed_negative", "simulation.seed", "-3", "simulation.seed", "-3",
     "must be an integer in [0, 9007199254740992]"},
    {"periods_zero", "simulation.periods", "0", "simulation.periods", "0", "must be in (0, 1e7]"},
    {"transient_too_long", "simulation.transient_periods", "20", "simulation.transient_periods", "20",
     "less than simulation.periods"},
    {"steps_per_contact_too_few", "simulation.steps_per_contact", "2", "simulation.steps_per_contact", "2",
     "must be 0 (the rule) or in [pi, 1e6]"},
    {"time_step_negative", "simulation.time_step", "-1e-6", "simulation.time_step", "-1e-06",
     "must not be negative"},
};

INSTANTIATE_TEST_SUITE_P(EveryKind, BadDesign, ::testing::ValuesIn(kBadCases),
                         [](const ::testing::TestParamInfo<BadCase>& i) {
                           return std::string(i.param.label);
                         });

TEST(DesignFile, CylinderRejectsBoxKeysWithAHint) {
  json j = json::parse(kGood);
  j["container"] = {{"shape", "cylinder"}, {"diameter", 0.03}, {"height", 0.03}, {"length", 0.03}};
  const std::string msg = load_error(j.dump(), {}, "cyl.json");
  EXPECT_NE(msg.find("cyl.json: container.length: unknown key for a cylinder"), std::string::npos) << msg;
  j["container"].erase("length");
  j["particles"]["diameter"] = 0.04;
  const std::string msg2 = load_error(j.dump(), {}, "cyl2.json");
  EXPECT_NE(msg2.find("cyl2.json: particles.diameter: must be less than container.diameter"),
            std::string::npos)
      << msg2;
}

TEST(DesignFile, RootMustBeAnObject) {
  const std::string msg = load_error("[1, 2, 3]", {}, "array.json");
  EXPECT_NE(msg.find("array.json: <root>: must be a JSON object (got [1,2,3])"), std::string::npos) << msg;
}

TEST(DesignFile, InvalidJsonNamesTheFileAndPosition) {
  const std::string msg = load_error(R"({"name": "x", "structure": {"mass": NaN}})", {}, "nan.json");
  EXPECT_NE(msg.find("nan.json: not valid JSON:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  EXPECT_EQ(msg.find("[json.exception"), std::string::npos) << msg;
  // A literal too large for a double is a parse error too, never an infinity.
  std::string big = kGood;
  big.replace(big.find("0.5"), 3, "1e999");
  EXPECT_NE(load_error(big, {}, "big.json").find("big.json: not valid JSON:"), std::string::npos);
  EXPECT_NE(load_error("", {}, "empty.json").find("empty.json: not valid JSON:"), std::string::npos);
}

TEST(DesignFile, DuplicateKeyIsRejected) {
  std::string text = kGood;
  text.replace(text.find(R"("count": 4)"), 10, R"("count": 4, "count": 40)");
  const std::string msg = load_error(text, {}, "dup.json");
  EXPECT_NE(msg.find("dup.json: particles.count: duplicate key"), std::string::npos) << msg;
  std::string top = kGood;
  top.replace(top.find(R"("gravity": 9.81)"), 15, R"("gravity": 9.81, "gravity": 0)");
  EXPECT_NE(load_error(top, {}, "dup2.json").find("dup2.json: gravity: duplicate key"), std::string::npos);
}

TEST(DesignFile, MissingFileAndDirectory) {
  const std::string missing = (scratch() / "no-such-design.json").string();
  try {
    load_design(missing);
    FAIL() << "accepted a missing file";
  } catch (const DesignError& e) {
    EXPECT_EQ(std::string(e.what()), missing + ": no such design file");
  }
  try {
    load_design(scratch().string());
    FAIL() << "accepted a directory";
  } catch (const DesignError& e) {
    EXPECT_EQ(std::string(e.what()), scratch().string() + ": is a directory, not a design file");
  }
}

TEST(DesignFile, GoodDesignLoadsWithDefaults) {
  const Design d = load_design(write_file("good.json", kGood));
  EXPECT_EQ(d.name, "good");
  EXPECT_DOUBLE_EQ(d.contact.wall_restitution, 0.75);
  EXPECT_DOUBLE_EQ(d.contact.particle_restitution, 0.75);
  EXPECT_DOUBLE_EQ(d.contact.wall_friction, 0.1);
  EXPECT_DOUBLE_EQ(d.contact.particle_friction, 0.1);
  EXPECT_EQ(d.container.shape, ContainerShape::box);
  EXPECT_EQ(d.container.units, 1);
  EXPECT_EQ(d.simulation.integrator, Integrator::verlet);
  EXPECT_TRUE(d.search.is_object());

  // Without a band the default is 0.8 fn to 1.2 fn.
  json j = json::parse(kGood);
  j["excitation"].erase("band");
  const Design b = design_from_json(j, "inline");
  EXPECT_DOUBLE_EQ(b.excitation.band_lo, 8.0);
  EXPECT_DOUBLE_EQ(b.excitation.band_hi, 12.0);
}

TEST(DesignFile, IntegersMayBeWrittenAsWholeFloats) {
  json j = json::parse(kGood);
  j["particles"]["count"] = 3.0;
  j["simulation"]["seed"] = 9007199254740992.0;  // 2^53, the largest seed
  const Design d = design_from_json(j, "inline");
  EXPECT_EQ(d.particles.count, 3);
  EXPECT_EQ(d.simulation.seed, std::uint64_t{1} << 53);
}

TEST(DesignFile, ZeroDampingIsFineWhenTheBandMissesResonanceOrTheStructureIsFixed) {
  json j = json::parse(kGood);
  j["structure"]["damping_ratio"] = 0;
  j["excitation"]["band"] = {12.0, 14.0};
  EXPECT_NO_THROW(design_from_json(j, "inline"));
  j["excitation"]["band"] = {8.0, 12.0};
  j["structure"]["fixed"] = true;
  EXPECT_NO_THROW(design_from_json(j, "inline"));
}

// --- --set overrides ----------------------------------------------------------------------

// A value of invalid UTF-8 (a fuzz_set input) passes the parser as a string; the error message
// of the unknown key must not then throw json's type_error instead of a DesignError.
TEST(Overrides, InvalidUtf8IsRefusedWithOneLine) {
  for (const std::string& bad : {std::string("sears=\xcd\xff"
                                             "contain"),
                                 std::string("name=\xff"), std::string("\xc3=1")}) {
    try {
      parse_override(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const DesignError& e) {
      EXPECT_NE(std::string(e.what()).find("not valid UTF-8"), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  }
  EXPECT_EQ(parse_override("name=d\xc3\xa9j\xc3\xa0").value,
            json("d\xc3\xa9j\xc3\xa0"));  // valid UTF-8 is fine
}

TEST(Overrides, ParseValuesAsJsonElseText) {
  EXPECT_EQ(parse_override("particles.count=8").value, json(8));
  EXPECT_EQ(parse_override("excitation.band=[9,13]").value, json::parse("[9,13]"));
  EXPECT_EQ(parse_override("name=hello").value, json("hello"));
  EXPECT_EQ(parse_override("simulation.integrator=\"rk4\"").value, json("rk4"));
  EXPECT_EQ(parse_override("description=a=b").value, json("a=b"));  // only the first '=' splits
  EXPECT_EQ(parse_override("particles.count=8").path, "particles.count");
}

TEST(Overrides, ApplyToTheLoadedDesign) {
  const std::string path = write_file("good.json", kGood);
  const Design d =
      load_design(path, {parse_override("particles.count=8"), parse_override("excitation.band=[9,11]"),
                         parse_override("simulation.integrator=rk4"), parse_override("name=renamed"),
                         parse_override("contact.wall_restitution=0.5")});
  EXPECT_EQ(d.particles.count, 8);
  EXPECT_DOUBLE_EQ(d.excitation.band_lo, 9);
  EXPECT_DOUBLE_EQ(d.excitation.band_hi, 11);
  EXPECT_EQ(d.simulation.integrator, Integrator::rk4);
  EXPECT_EQ(d.name, "renamed");
  EXPECT_DOUBLE_EQ(d.contact.wall_restitution, 0.5);
  EXPECT_DOUBLE_EQ(d.contact.particle_restitution, 0.75);
  EXPECT_EQ(d.raw["particles"]["count"], json(8));  // raw is the JSON after overrides
  // The last override of a path wins.
  const Design e =
      load_design(path, {parse_override("particles.count=8"), parse_override("particles.count=2")});
  EXPECT_EQ(e.particles.count, 2);
}

TEST(Overrides, UnknownPathIsRejectedByValidation) {
  const std::string path = write_file("good.json", kGood);
  const std::string msg = load_error(kGood, {parse_override("particles.cout=8")}, "good.json");
  EXPECT_EQ(
      msg,
      path + ": particles.cout: unknown key (did you mean \"count\"?) (got 8) [set by --set particles.cout]");
  const std::string msg2 = load_error(kGood, {parse_override("solver.order=4")}, "good.json");
  EXPECT_EQ(msg2, path + ": solver: unknown key (got {\"order\":4}) [set by --set solver.order]");
}

// A mistyped key is named with the nearest one the section knows (an edit or a swapped pair of
// letters for every three), and a key near none gets no guess.
TEST(Overrides, AMistypedKeyGetsTheNearestKnownOne) {
  const std::string path = write_file("good.json", kGood);
  EXPECT_NE(load_error(kGood, {parse_override("simulation.perods=8")}, "good.json")
                .find("did you mean \"periods\""),
            std::string::npos);
  EXPECT_NE(
      load_error(kGood, {parse_override("particles.cuont=8")}, "good.json").find("did you mean \"count\""),
      std::string::npos);
  EXPECT_NE(load_error(kGood, {parse_override("Gravity=9.81")}, "good.json").find("did you mean \"gravity\""),
            std::string::npos);
  EXPECT_EQ(load_error(kGood, {parse_override("particles.zzz=8")}, "good.json").find("did you mean"),
            std::string::npos);
  EXPECT_EQ(edit_distance("cuont", "count"), 1u);
  EXPECT_EQ(edit_distance("periods", "periods"), 0u);
  EXPECT_EQ(nearest_key("max_eval", {"max_evals", "presample"}), "max_evals");
}

TEST(Overrides, BadValueNamesTheOverride) {
  const std::string path = write_file("good.json", kGood);
  EXPECT_EQ(load_error(kGood, {parse_override("contact.restitution=1.5")}, "good.json"),
            path + ": contact.restitution: must be in (0, 1] (got 1.5) [set by --set contact.restitution]");
  EXPECT_EQ(load_error(kGood, {parse_override("structure.mass=nan")}, "good.json"),
            path + ": structure.mass: must be a number (got \"nan\") [set by --set structure.mass]");
  // An override elsewhere is not blamed for a problem it did not cause.
  json j = json::parse(kGood);
  j["structure"]["mass"] = -1;
  const std::string msg = load_error(j.dump(), {parse_override("particles.count=3")}, "neg.json");
  EXPECT_EQ(msg.find("[set by"), std::string::npos) << msg;
}

TEST(Overrides, CannotDescendIntoAValue) {
  const std::string path = write_file("good.json", kGood);
  const std::string msg = load_error(kGood, {parse_override("gravity.x=1")}, "good.json");
  EXPECT_EQ(msg.rfind(path + ": gravity: --set gravity.x cannot descend", 0), 0u) << msg;
  EXPECT_NE(msg.find("(got 9.81)"), std::string::npos) << msg;
}

TEST(Overrides, MalformedAssignmentsAreRejected) {
  for (const char* bad :
       {"particles.count", "=8", "particles..count=8", ".count=8", "particles.=8", "particles.count="}) {
    try {
      parse_override(bad);
      ADD_FAILURE() << "accepted \"" << bad << "\"";
    } catch (const DesignError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind("--set: ", 0), 0u) << msg;
      EXPECT_NE(msg.find(bad), std::string::npos) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
}

// --- the shipped designs ------------------------------------------------------------------

std::vector<fs::path> shipped_designs() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(designs_dir()))
    if (e.path().extension() == ".json") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

TEST(ShippedDesigns, EveryOneLoadsAndSaysWhereItsNumbersComeFrom) {
  const auto files = shipped_designs();
  ASSERT_GE(files.size(), 5u);
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    Design d;
    ASSERT_NO_THROW(d = load_design(f.string()));
    EXPECT_EQ(d.name, f.stem().string());
    EXPECT_GT(d.description.size(), 80u);
    EXPECT_GT(mass_ratio(d), 0);
    EXPECT_LE(filling_ratio(d), max_filling_ratio);
  }
}

// Table I numbers and our hand derivations (the designs' descriptions show the arithmetic).
constexpr double kAcrylicVolume = std::numbers::pi / 6 * 0.006 * 0.006 * 0.006;  // 1.1310e-7 m^3
constexpr double kAcrylicMass = 1190 * kAcrylicVolume;                           // 1.3459e-4 kg

double table1_restitution() {  // damper damping ratio 0.1 as a restitution
  const double z = 0.1;
  return std::exp(-z * std::numbers::pi / std::sqrt(1 - z * z));
}

Design shipped(const std::string& name) {
  return load_design((designs_dir() / (name + ".json")).string());
}

void expect_table1_contact(const Design& d) {
  EXPECT_NEAR(d.contact.wall_restitution, table1_restitution(), 1e-5);
  EXPECT_NEAR(d.contact.particle_restitution, table1_restitution(), 1e-5);
  EXPECT_NEAR(table1_restitution(), 0.72925, 1e-5);
  EXPECT_DOUBLE_EQ(d.contact.wall_friction, 0.52);
  EXPECT_DOUBLE_EQ(d.contact.particle_friction, 0.52);
  EXPECT_DOUBLE_EQ(d.contact.wall_stiffness, 1.3e5);
  EXPECT_DOUBLE_EQ(d.contact.particle_stiffness, 1.0e5);
  EXPECT_DOUBLE_EQ(d.excitation.amplitude, 0.0005);
  EXPECT_DOUBLE_EQ(d.particles.diameter, 0.006);
  EXPECT_DOUBLE_EQ(d.particles.density, 1190);
}

TEST(ShippedDesigns, Figure9With200Particles) {
  const Design d = shipped("saeki2002-fig9-mu092");
  expect_table1_contact(d);
  EXPECT_EQ(d.particles.count, 200);
  EXPECT_EQ(d.container.units, 1);
  EXPECT_EQ(d.container.shape, ContainerShape::box);
  EXPECT_DOUBLE_EQ(d.structure.damping_ratio, 0.0027);
  EXPECT_NEAR(d.structure.mass, 200 * kAcrylicMass / 0.092, 1e-7);  // 0.29258 kg
  EXPECT_NEAR(mass_ratio(d), 0.092, 1e-6);
  EXPECT_NEAR(filling_ratio(d), 0.27, 1e-6);
  EXPECT_NEAR(cavity_volume(d), 200 * kAcrylicVolume / 0.27, 1e-10);
}

TEST(ShippedDesigns, Figure9With250ParticlesUsesTheSameStructureAndBox) {
  const Design d = shipped("saeki2002-fig9-mu115");
  const Design d200 = shipped("saeki2002-fig9-mu092");
  expect_table1_contact(d);
  EXPECT_EQ(d.particles.count, 250);
  EXPECT_DOUBLE_EQ(d.structure.mass, d200.structure.mass);
  EXPECT_DOUBLE_EQ(cavity_volume(d), cavity_volume(d200));
  EXPECT_NEAR(mass_ratio(d), 0.115, 1e-6);
  EXPECT_NEAR(filling_ratio(d), 0.3375, 1e-6);  // Table I: 0.34, to two figures
  EXPECT_NEAR(filling_ratio(d), 0.34, 0.005);
}

TEST(ShippedDesigns, Figure10FiveCylinders) {
  const Design d = shipped("saeki2005-fig10");
  expect_table1_contact(d);
  EXPECT_EQ(d.container.shape, ContainerShape::cylinder);
  EXPECT_EQ(d.container.units, 5);
  EXPECT_EQ(d.particles.count, 192);
  EXPECT_DOUBLE_EQ(d.container.width, d.container.length);
  EXPECT_DOUBLE_EQ(d.structure.damping_ratio, 0.0065);
  EXPECT_NEAR(d.structure.mass, 5 * 192 * kAcrylicMass / 0.098, 1e-6);  // 1.3184 kg
  EXPECT_NEAR(total_particle_mass(d), 960 * kAcrylicMass, 1e-12);
  EXPECT_NEAR(mass_ratio(d), 0.098, 1e-6);
  EXPECT_NEAR(filling_ratio(d), 0.26, 1e-6);
  EXPECT_NEAR(cavity_volume(d), std::numbers::pi / 4 * 0.05 * 0.05 * d.container.height, 1e-15);
}

TEST(ShippedDesigns, ParametricBaselineAndQuickstart) {
  const Design b = shipped("parametric-baseline");
  EXPECT_NEAR(mass_ratio(b), 0.027, 1e-6);  // section 4's mu
  EXPECT_DOUBLE_EQ(b.structure.mass, 0.573);
  EXPECT_DOUBLE_EQ(b.structure.natural_frequency, 11.4);
  const Design q = shipped("quickstart");
  const double mq = 4 * 7800 * std::numbers::pi / 6 * std::pow(0.0073, 3);
  EXPECT_NEAR(mass_ratio(q), mq / 0.573, 1e-12);                                                  // 0.0111
  EXPECT_NEAR(filling_ratio(q), 4 * std::numbers::pi / 6 * std::pow(0.0073, 3) / 2.7e-5, 1e-12);  // 0.0302
}

}  // namespace
}  // namespace pdamp
