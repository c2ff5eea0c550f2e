// The Python module `pdamp`: a thin driver like the command line, and built on its pieces. It
// loads designs with the CLI's reader and --set overrides (app/cli_common.h), calls the libraries'
// runs as the commands do, and returns the commands' JSON answers as Python objects, with the
// series beside them as numpy arrays. A run goes on a thread of its own with the GIL released;
// the calling thread waits in short slices and checks for signals, so Ctrl-C sets the run's stop
// flag (the one the CLI's SIGINT handler sets) and raises KeyboardInterrupt once the run has
// stopped.
#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <future>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/cli_common.h"
#include "app/cli_optimize.h"
#include "app/cli_sim.h"
#include "app/cli_study.h"
#include "optimize/optimizer.h"
#include "optimize/study.h"
#include "report/report.h"
#include "report/study_report.h"
#include "sim/design.h"
#include "sim/run.h"

namespace py = pybind11;
using nlohmann::json;

namespace pdamp::python {
namespace {

py::object to_python(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return py::none();
    case json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case json::value_t::number_integer:
      return py::int_(j.get<std::int64_t>());
    case json::value_t::number_unsigned:
      return py::int_(j.get<std::uint64_t>());
    case json::value_t::number_float:
      return py::float_(j.get<double>());
    case json::value_t::string:
      return py::str(j.get_ref<const std::string&>());
    case json::value_t::array: {
      py::list l;
      for (const json& x : j) l.append(to_python(x));
      return l;
    }
    case json::value_t::object: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return d;
    }
    default:
      throw std::runtime_error("a JSON value without a Python equivalent");
  }
}

// A Python value as JSON; `path` names it in a TypeError. numpy scalars and arrays go through
// their tolist().
json from_python(py::handle o, const std::string& path) {
  if (o.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(o)) return o.cast<bool>();
  if (py::isinstance<py::int_>(o)) {
    if (o.cast<py::int_>() < py::int_(0)) return o.cast<std::int64_t>();
    return o.cast<std::uint64_t>();
  }
  if (py::isinstance<py::float_>(o)) return o.cast<double>();
  if (py::isinstance<py::str>(o)) return o.cast<std::string>();
  if (py::isinstance<py::dict>(o)) {
    json j = json::object();
    for (auto [k, v] : o.cast<py::dict>()) {
      if (!py::isinstance<py::str>(k))
        throw py::type_error(
            fmt::format("{}: a key must be a string (got {})", path, py::repr(k).cast<std::string>()));
      const std::string key = k.cast<std::string>();
      j[key] = from_python(v, path + "." + key);
    }
    return j;
  }
  if (py::isinstance<py::list>(o) || py::isinstance<py::tuple>(o)) {
    json j = json::array();
    std::size_t i = 0;
    for (py::handle x : o) j.push_back(from_python(x, fmt::format("{}[{}]", path, i++)));
    return j;
  }
  if (py::hasattr(o, "tolist")) return from_python(o.attr("tolist")(), path);
  throw py::type_error(fmt::format("{}: a {} is not a JSON value", path,
                                   py::str(o.get_type().attr("__name__")).cast<std::string>()));
}

py::array_t<double> array_of(const std::vector<double>& v) {
  return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
}

// The numbers under `key` of each record of the array j[list], as a numpy array (NaN where a
// record has none, e.g. a refused study point).
py::array_t<double> column(const json& j, const std::string& list, const std::string& key) {
  std::vector<double> v;
  for (const json& x : j.at(list))
    v.push_back(x.contains(key) && x.at(key).is_number() ? x.at(key).get<double>()
                                                         : std::numeric_limits<double>::quiet_NaN());
  return array_of(v);
}

// A design as loaded, with where it came from: the file (or "<dict>"), the overrides applied and
// the seed, which make the CLI's reproduce line.
struct LoadedDesign {
  cli::Common origin;
  bool from_file = false;
  Design design;
};

// A pdamp.Design, a dict or a file path, with `set` and `seed` applied (a Design's on top of
// the overrides it was loaded with).
LoadedDesign load(const py::object& source, const std::vector<std::string>& set,
                  std::optional<std::uint64_t> seed) {
  LoadedDesign out;
  if (py::isinstance<LoadedDesign>(source)) {
    const LoadedDesign& base = source.cast<const LoadedDesign&>();
    cli::Common c;
    c.design_path = base.design.source;
    c.sets = set;
    c.seed = seed;
    out.design = cli::load(c, &base.design.raw);
    out.origin = base.origin;
    out.origin.sets.insert(out.origin.sets.end(), set.begin(), set.end());
    if (seed) out.origin.seed = seed;
    out.from_file = base.from_file;
    return out;
  }
  out.origin.sets = set;
  out.origin.seed = seed;
  if (py::isinstance<py::dict>(source)) {
    const json j = from_python(source, "design");
    out.origin.design_path = "<dict>";
    out.design = cli::load(out.origin, &j);
    return out;
  }
  if (py::isinstance<py::str>(source) || py::hasattr(source, "__fspath__")) {
    out.origin.design_path = py::module_::import("os").attr("fspath")(source).cast<std::string>();
    out.design = cli::load(out.origin);
    out.from_file = true;
    return out;
  }
  throw py::type_error("design: a pdamp.Design, a dict or a file path");
}

// An answer as the command's --json prints it: with the version, and the command line that
// reproduces it for a design read from a file (none for a dict).
void finish(json& j, bool from_file, const cli::Common& c, const std::string& command,
            const std::string& extra) {
  if (from_file)
    j["reproduce"] = cli::reproduce_line(command, c, extra);
  else
    j.erase("reproduce");
  j["pdamp_version"] = PDAMP_VERSION;
}

void check_threads(int threads) {
  if (threads < 0 || threads > 4096)
    throw py::value_error(fmt::format("threads: must be in [0, 4096], 0 for all cores (got {})", threads));
}

// A design to run: threads checked, then loaded with its overrides, the run's threads and
// --force in its command-line origin (the limits and the reproduce line read them there).
LoadedDesign load_for_run(const py::object& design, const std::vector<std::string>& set,
                          std::optional<std::uint64_t> seed, int threads, bool force) {
  check_threads(threads);
  LoadedDesign ld = load(design, set, seed);
  ld.origin.threads = threads;
  ld.origin.force = force;
  return ld;
}

// Runs work(stop) on a thread of its own with the GIL released. This thread waits in slices of
// 50 ms, each time taking the GIL to run Python's signal handlers: when one raises (Ctrl-C's
// KeyboardInterrupt), the stop flag is set, the run is waited for and the exception raised here.
// Otherwise the run's result, or the exception it threw.
template <class F>
auto interruptible(F&& work) -> decltype(work(static_cast<const std::atomic<bool>*>(nullptr))) {
  using Result = decltype(work(static_cast<const std::atomic<bool>*>(nullptr)));
  std::atomic<bool> stop{false};
  std::optional<Result> result;
  std::exception_ptr error;
  bool interrupted = false;
  {
    py::gil_scoped_release release;
    std::promise<void> done;
    std::future<void> finished = done.get_future();
    std::thread worker([&] {
      try {
        result.emplace(work(&stop));
      } catch (...) {
        error = std::current_exception();
      }
      done.set_value();
    });
    while (finished.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) {
        interrupted = true;
        stop.store(true);
        break;
      }
    }
    worker.join();
  }
  if (interrupted) throw py::error_already_set();  // the handler's exception, still pending
  if (error) std::rethrow_exception(error);
  return std::move(*result);
}

py::object simulate(const py::object& design, std::optional<double> frequency,
                    const std::vector<std::string>& set, std::optional<std::uint64_t> seed, int threads,
                    bool force) {
  const LoadedDesign ld = load_for_run(design, set, seed, threads, force);
  const Design& d = ld.design;
  const cli::Common& c = ld.origin;
  const double f = cli::simulate_frequency(d, frequency);
  cli::check_limits(c, d, {f});
  const Model m = cli::naming_design(d, [&] { return compile_model(d, f); });
  const FrequencyResult fr = interruptible([&](const std::atomic<bool>* stop) {
    ParallelOptions po;
    po.threads = threads;
    po.stop = stop;
    return cli::naming_design(d, [&] { return run_frequencies(d, {f}, po)[0]; });
  });
  json j = cli::simulate_json(d, m, fr, "");
  finish(j, ld.from_file, c, "simulate", fmt::format("--frequency {}", f));
  py::dict out = to_python(j);
  py::list runs = out["runs"];
  for (std::size_t i = 0; i < fr.replicates.size(); ++i)
    runs[i]["batch_sigma"] = array_of(fr.replicates[i].batch_sigma);
  return out;
}

py::object sweep(const py::object& design, std::optional<int> points, const std::vector<std::string>& set,
                 std::optional<std::uint64_t> seed, int threads, bool force) {
  const LoadedDesign ld = load_for_run(design, set, seed, threads, force);
  const Design& d = ld.design;
  const cli::Common& c = ld.origin;
  const int n = cli::sweep_points(d, points);
  cli::check_limits(c, d, band_frequencies(d, n));
  const SweepResult s = interruptible([&](const std::atomic<bool>* stop) {
    ParallelOptions po;
    po.threads = threads;
    po.stop = stop;
    return cli::naming_design(d, [&] { return pdamp::sweep(d, n, po); });
  });
  json j = cli::sweep_json(d, s, "");
  finish(j, ld.from_file, c, "sweep", fmt::format("--points {}", n));
  py::dict out = to_python(j);
  for (const char* key : {"frequency_hz", "sigma_x", "sigma_x_stderr", "sigma_x0", "eme"})
    out[key] = column(j, "points", key);
  return out;
}

py::object optimize(const py::object& design, const std::string& algorithm, std::optional<int> max_evals,
                    std::optional<double> time_limit, bool amplitude, const std::vector<std::string>& set,
                    std::optional<std::uint64_t> seed, int threads, bool force) {
  const LoadedDesign ld = load_for_run(design, set, seed, threads, force);
  const Design& d = ld.design;
  cli::SearchArgs a;
  a.common = ld.origin;
  a.algorithm = algorithm;
  a.max_evals = max_evals;
  a.time_limit = time_limit;
  a.no_amplitude = !amplitude;
  const opt::SearchSpec s = cli::spec_of(d, a);
  cli::check_search_limits(a.common, d, s);
  const opt::OptimizeResult r = interruptible([&](const std::atomic<bool>* stop) {
    opt::RunOptions ro;
    ro.threads = threads;
    ro.stop = stop;
    ro.amplitude = amplitude;
    return opt::optimize_design(d, s, ro);
  });
  json j = opt::result_json(r, "");
  finish(j, ld.from_file, a.common, "optimize", cli::search_flags(a));
  py::dict out = to_python(j);
  py::dict curve;
  for (const char* key : {"frequency_hz", "sigma_x", "sigma_x_stderr", "sigma_x0"})
    curve[key] = column(j, "response", key);
  out["response_curve"] = curve;
  return out;
}

py::object study(const py::object& design, const std::vector<std::string>& vary, const std::string& mass_by,
                 const std::vector<std::string>& set, std::optional<std::uint64_t> seed, int threads,
                 bool force) {
  check_threads(threads);
  cli::StudyArgs a;
  a.vary = vary;
  a.mass_by = mass_by;
  a.common.sets = set;
  a.common.seed = seed;
  a.common.threads = threads;
  a.common.force = force;
  // The study splits `set` into design paths and derived fields itself, so the design is read
  // here without it: a Design's JSON, a dict, or a file (a design or a study file).
  std::string plot_x;
  opt::Study s;
  cli::Common origin = a.common;
  bool from_file = true;
  if (py::isinstance<LoadedDesign>(design)) {
    const LoadedDesign& base = design.cast<const LoadedDesign&>();
    a.common.design_path = base.design.source;
    s = cli::build_study(a, plot_x, &base.design.raw);
    origin = base.origin;
    origin.sets.insert(origin.sets.end(), set.begin(), set.end());
    if (seed) origin.seed = seed;
    from_file = base.from_file;
  } else if (py::isinstance<py::dict>(design)) {
    const json j = from_python(design, "design");
    a.common.design_path = "<dict>";
    s = cli::build_study(a, plot_x, &j);
    from_file = false;
  } else if (py::isinstance<py::str>(design) || py::hasattr(design, "__fspath__")) {
    a.common.design_path = py::module_::import("os").attr("fspath")(design).cast<std::string>();
    s = cli::build_study(a, plot_x);
    origin.design_path = a.common.design_path;
  } else {
    throw py::type_error("design: a pdamp.Design, a dict or a file path (a design or a study file)");
  }
  cli::check_study_limits(a.common, s);
  const opt::StudyResult r = interruptible([&](const std::atomic<bool>* stop) {
    opt::StudyOptions o;
    o.threads = threads;
    o.stop = stop;
    return cli::naming_design(s.base, [&] { return opt::run_study(s, o); });
  });
  json j = opt::study_json(s, r, "");
  finish(j, from_file, origin, "study", cli::study_flags(a));
  py::dict out = to_python(j);
  // Every numeric column of the points, NaN at a refused point.
  py::dict columns;
  if (!j.at("points").empty()) {
    std::vector<std::string> keys;
    for (const json& p : j.at("points"))
      for (auto it = p.begin(); it != p.end(); ++it)
        if (it.value().is_number() && std::find(keys.begin(), keys.end(), it.key()) == keys.end())
          keys.push_back(it.key());
    for (const std::string& k : keys) columns[py::str(k)] = column(j, "points", k);
  }
  out["columns"] = columns;
  return out;
}

}  // namespace
}  // namespace pdamp::python

PYBIND11_MODULE(pdamp, m) {
  using namespace pdamp;
  using namespace pdamp::python;
  m.doc() =
      "pdamp: particle-damper simulation and design optimisation. load() reads a design from a dict or a "
      "file; simulate(), sweep(), optimize() and study() run it as the command line's commands do and "
      "return their JSON answers as dicts, series as numpy arrays. Ctrl-C stops a run.";
  m.attr("__version__") = PDAMP_VERSION;

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const DesignError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const cli::UsageError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const opt::StudyError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<LoadedDesign>(m, "Design", "A validated design, with the file and overrides it came from")
      .def_property_readonly("name", [](const LoadedDesign& ld) { return ld.design.name; })
      .def_property_readonly("description", [](const LoadedDesign& ld) { return ld.design.description; })
      .def_property_readonly("source", [](const LoadedDesign& ld) { return ld.design.source; })
      .def_property_readonly("mass_ratio", [](const LoadedDesign& ld) { return mass_ratio(ld.design); })
      .def_property_readonly("filling_ratio", [](const LoadedDesign& ld) { return filling_ratio(ld.design); })
      .def(
          "to_dict", [](const LoadedDesign& ld) { return to_python(ld.design.raw); },
          "The design's JSON as read, overrides applied")
      .def(
          "resolved", [](const LoadedDesign& ld) { return to_python(design_to_json(ld.design)); },
          "Every field of the design, defaults included")
      .def("__repr__", [](const LoadedDesign& ld) {
        return fmt::format("<pdamp.Design '{}' from {}>", ld.design.name, ld.design.source);
      });

  m.def("load", &pdamp::python::load, py::arg("design"), py::kw_only(),
        py::arg("set") = std::vector<std::string>{}, py::arg("seed") = py::none(),
        "A design from a dict, a file path or a Design, with overrides set=['PATH=VALUE', ...] (as --set) "
        "and seed (as --seed). Raises ValueError naming the field on a bad design.");
  m.def("simulate", &pdamp::python::simulate, py::arg("design"), py::kw_only(),
        py::arg("frequency") = py::none(), py::arg("set") = std::vector<std::string>{},
        py::arg("seed") = py::none(), py::arg("threads") = 0, py::arg("force") = false,
        "One frequency (default: the bare structure's peak) over the design's replicates: the answer of "
        "`pdamp simulate --json`, each run's batch_sigma as a numpy array.");
  m.def("sweep", &pdamp::python::sweep, py::arg("design"), py::kw_only(), py::arg("points") = py::none(),
        py::arg("set") = std::vector<std::string>{}, py::arg("seed") = py::none(), py::arg("threads") = 0,
        py::arg("force") = false,
        "The band at `points` frequencies (default: simulation.points): the answer of `pdamp sweep --json`, "
        "with frequency_hz, sigma_x, sigma_x_stderr, sigma_x0 and eme as numpy arrays.");
  m.def("optimize", &pdamp::python::optimize, py::arg("design"), py::kw_only(), py::arg("algorithm") = "",
        py::arg("max_evals") = py::none(), py::arg("time_limit") = py::none(), py::arg("amplitude") = true,
        py::arg("set") = std::vector<std::string>{}, py::arg("seed") = py::none(), py::arg("threads") = 0,
        py::arg("force") = false,
        "The design's search (its search section; algorithm, max_evals and time_limit as the options of "
        "`pdamp optimize`): the answer of `pdamp optimize --json`, the optimum's response as numpy arrays "
        "in response_curve.");
  m.def("study", &pdamp::python::study, py::arg("design"), py::arg("vary") = std::vector<std::string>{},
        py::kw_only(), py::arg("mass_by") = "", py::arg("set") = std::vector<std::string>{},
        py::arg("seed") = py::none(), py::arg("threads") = 0, py::arg("force") = false,
        "A grid over one or two fields, vary=['NAME=FROM:TO:COUNT', ...] as --vary (a study file's when "
        "empty): the answer of `pdamp study --json`, every numeric column of the points as a numpy array "
        "in columns.");
}
