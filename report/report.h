// Design reports: a concise text report for the terminal, one JSON object for scripts, and a
// Markdown report with pictures drawn by gnuplot (SVG): the optimum's response against the bare
// structure, R against the gap clearance, the convergence history; with the settings and seeds
// that reproduce it. Every file is written atomically (exec/output.h).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "optimize/optimizer.h"
#include "optimize/trade.h"

namespace pdamp::opt {

std::string text_report(const OptimizeResult& r, const std::string& reproduce);
nlohmann::json result_json(const OptimizeResult& r, const std::string& reproduce);

// Writes the Markdown report to `path` and its pictures beside it (PATH-STEM-*.svg, or .png when
// `format` is "png"). A picture gnuplot cannot draw is left out with a line saying why. Returns
// the files written.
std::vector<std::string> write_markdown_report(const OptimizeResult& r, const std::string& path,
                                               const std::string& reproduce,
                                               const std::string& format = "svg");

std::string trade_text(const TradeResult& t, const std::string& reproduce);
nlohmann::json trade_json(const TradeResult& t, const std::string& reproduce);
// The trade table as CSV, one row per mass ratio, numbers only (no times): the same design and
// seeds give the same file byte for byte, however the run was interrupted and resumed.
std::string trade_csv(const TradeResult& t);
std::vector<std::string> write_trade_report(const TradeResult& t, const std::string& path,
                                            const std::string& reproduce, const std::string& format = "svg");

}  // namespace pdamp::opt
