#include "app/cli_help.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <iostream>
#include <map>
#include <memory>
#include <set>

namespace pdamp::cli {
namespace {

// Each command's example: a line a user can paste in the repository's root (or with the
// installed designs' folder in place of designs/).
const std::map<std::string, std::vector<std::string>>& examples() {
  static const std::map<std::string, std::vector<std::string>> table = {
      {"init",
       {"pdamp init floor.json --frequency 5 --mass 200 --damping 0.02 --amplitude 1e-3 --mass-ratio 0.02",
        "pdamp init bay.json --frequency 8 --mass 50 --damping 0.01 --amplitude 5e-4 --material tungsten "
        "--count 8"}},
      {"simulate",
       {"pdamp simulate designs/quickstart.json",
        "pdamp simulate designs/quickstart.json --frequency 11 --set particles.count=8 --json",
        "pdamp simulate designs/quickstart.json --vtk frames --dump run.dump"}},
      {"sweep",
       {"pdamp sweep designs/quickstart.json --points 15 --csv sweep.csv",
        "pdamp sweep designs/floor-5hz.json --set 'excitation.band=[4.6,5.3]' --set "
        "simulation.replicates=4"}},
      {"optimize",
       {"pdamp optimize designs/quickstart.json",
        "pdamp optimize designs/floor-5hz.json --report floor.md --pictures png",
        "pdamp optimize designs/quickstart.json --algorithm sbplx --max-evals 12 --json"}},
      {"trade", {"pdamp trade designs/quickstart.json --mass-ratios 0.005,0.01,0.02 --csv trade.csv"}},
      {"study",
       {"pdamp study designs/quickstart.json --vary particles.count=1:8:4 --csv count.csv --plot count.svg",
        "pdamp study studies/fig14-container.json --csv fig14.csv"}},
      {"scan", {"pdamp scan designs/quickstart.json --counts 4 --lengths 0.012:0.045:12 --csv scan.csv"}},
      {"bench",
       {"pdamp bench --list", "pdamp bench --scene quickstart --quick", "pdamp bench --peer lammps --quick"}},
      {"completion",
       {"pdamp completion bash > ~/.local/share/bash-completion/completions/pdamp",
        "source <(pdamp completion bash)"}},
      {"help", {"pdamp help optimize"}},
  };
  return table;
}

// Options whose value is a path: the completion offers file names after them.
bool takes_path(const CLI::Option* o) {
  static const std::vector<std::string> paths = {
      "--csv",      "--report",        "--checkpoint", "--trace",        "--dump",
      "--vtk",      "--plot",          "--plot-eme",   "--plot-impacts", "--plot-filling",
      "--plot-min", "--reference-dir", "--peer-dir",   "--lmp"};
  for (const std::string& name : o->get_lnames())
    for (const std::string& p : paths)
      if (p.compare(2, std::string::npos, name) == 0) return true;
  return false;
}

}  // namespace

void add_examples(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands({})) {
    const auto it = examples().find(sub->get_name());
    if (it == examples().end()) continue;
    std::string text = "\nExamples:\n";
    for (const std::string& line : it->second) text += "  " + line + "\n";
    sub->footer(text);
  }
}

std::string bash_completion(const CLI::App& app) {
  std::vector<std::string> commands;
  std::string cases;
  std::set<std::string> path_options;
  for (const CLI::App* sub : app.get_subcommands({})) {
    commands.push_back(sub->get_name());
    std::vector<std::string> options;
    for (const CLI::Option* o : sub->get_options()) {
      for (const std::string& name : o->get_lnames()) {
        options.push_back(fmt::format("--{}", name));
        if (takes_path(o)) path_options.insert(fmt::format("--{}", name));
      }
    }
    cases += fmt::format("    {}) opts=\"{}\" ;;\n", sub->get_name(), fmt::join(options, " "));
  }
  const std::string names = fmt::format("{}", fmt::join(commands, " "));
  return fmt::format(
      R"(# bash completion for pdamp (made by `pdamp completion bash`)
_pdamp() {{
  local cur prev cmd opts
  cur="${{COMP_WORDS[COMP_CWORD]}}"
  prev="${{COMP_WORDS[COMP_CWORD-1]}}"
  if [ "$COMP_CWORD" -eq 1 ]; then
    COMPREPLY=($(compgen -W "{0} --help --version" -- "$cur"))
    return
  fi
  cmd="${{COMP_WORDS[1]}}"
  if [ "$cmd" = help ] && [ "$COMP_CWORD" -eq 2 ]; then
    COMPREPLY=($(compgen -W "{0}" -- "$cur"))
    return
  fi
  case "$prev" in
    {1}) COMPREPLY=($(compgen -f -- "$cur")); return ;;
  esac
  case "$cmd" in
{2}    *) opts="" ;;
  esac
  if [[ "$cur" == -* ]]; then
    COMPREPLY=($(compgen -W "$opts" -- "$cur"))
  else
    COMPREPLY=($(compgen -f -- "$cur"))
  fi
}}
complete -o filenames -F _pdamp pdamp
)",
      names, path_options.empty() ? "--never" : fmt::format("{}", fmt::join(path_options, "|")), cases);
}

void add_completion_command(CLI::App& app, std::vector<std::function<int()>>& runners) {
  auto shell = std::make_shared<std::string>();
  CLI::App* s = app.add_subcommand("completion", "Print the shell completion script: pdamp completion bash");
  s->add_option("shell", *shell, "The shell (bash)")->required()->check(CLI::IsMember({"bash"}));
  runners.push_back([s, shell, &app]() -> int {
    if (!s->parsed()) return -1;
    std::cout << bash_completion(app);
    return 0;
  });
}

}  // namespace pdamp::cli
