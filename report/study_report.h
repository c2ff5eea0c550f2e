// A study's text table, JSON and pictures.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "optimize/study.h"

namespace pdamp::opt {

// Text table, JSON, and pictures (gnuplot SVG via run_gnuplot, one curve per value of the second
// axis). `y` is "ratio" (with error bars), "eme", "impacts" (useful and harmful ratios),
// "filling_ratio", or "min_ratio" (the smallest R over the first axis against the second).
// `x` is the abscissa column (default: the first axis). Returns "" or why there is no picture.
std::string study_table(const Study& s, const StudyResult& r);
nlohmann::json study_json(const Study& s, const StudyResult& r, const std::string& reproduce);
std::string plot_study(const Study& s, const StudyResult& r, const std::string& y, const std::string& x,
                       const std::string& out);

}  // namespace pdamp::opt
