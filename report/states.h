// How seeds that fall into different states (sim/states.h) are written: a JSON object and, when
// the seeds split, one text line giving each state with its share of seeds and its sigma_x.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "sim/states.h"

namespace pdamp {

nlohmann::json states_json(const SeedStates& s);
// "  STATES    ..." and a newline when split; empty otherwise.
std::string states_text(const SeedStates& s);

}  // namespace pdamp
