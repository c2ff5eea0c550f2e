// The one gnuplot launcher: every picture the tool draws goes through run_gnuplot.
#pragma once

#include <string>

namespace pdamp::opt {

// A single-quoted gnuplot string ('' for a quote inside).
std::string gnuplot_quote(const std::string& s);

// Runs gnuplot on `body` (after a terminal and output line it adds) to write `out` atomically,
// SVG or, for a name ending in .png, PNG (pngcairo). Returns an empty string on success, else
// why the picture is missing, with the first line gnuplot wrote to stderr.
struct PictureSize {
  int width = 0, height = 0;  // pixels; 0: 760 x 460 for SVG, 900 x 540 for PNG
};
std::string run_gnuplot(const std::string& body, const std::string& out, PictureSize size = {});

}  // namespace pdamp::opt
