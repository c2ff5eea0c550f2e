#include "report/gnuplot.h"

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "exec/output.h"

namespace pdamp::opt {

namespace fs = std::filesystem;

std::string gnuplot_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("''") : std::string(1, c);
  return o + "'";
}

std::string run_gnuplot(const std::string& body, const std::string& out, PictureSize size) {
  try {
    check_writable(out);
  } catch (const std::exception& e) {
    return e.what();
  }
  const std::string tmp = fmt::format("{}.tmp.{}", out, static_cast<long>(getpid()));
  const std::string err = tmp + ".err";
  std::string err_sh = "'";  // the stderr file, single-quoted for the shell
  for (char ch : err) err_sh += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  err_sh += "'";
  FILE* g = popen(fmt::format("gnuplot 2>{}", err_sh).c_str(), "w");
  if (!g) return "gnuplot could not be started";
  const bool png = out.size() > 4 && out.compare(out.size() - 4, 4, ".png") == 0;
  const int w = size.width > 0 ? size.width
                : png          ? 900
                               : 760,
            h = size.height > 0 ? size.height
                : png           ? 540
                                : 460;
  const std::string terminal =
      png ? fmt::format("set terminal pngcairo size {},{} font 'sans,11' background rgb 'white'\n", w, h)
          : fmt::format("set terminal svg size {},{} font 'sans,12' background rgb 'white'\n", w, h);
  const std::string script = terminal + "set output " + gnuplot_quote(tmp) + "\n" + body + "unset output\n";
  std::fwrite(script.data(), 1, script.size(), g);
  const int status = pclose(g);
  std::string first_error;
  {
    std::ifstream in(err);
    std::getline(in, first_error);
  }
  std::error_code ec;
  fs::remove(err, ec);
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0 || !fs::exists(tmp, ec) ||
      fs::file_size(tmp, ec) == 0) {
    fs::remove(tmp, ec);
    if (status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 127) return "gnuplot is not installed";
    return fmt::format("gnuplot failed (status {}){}{}", status, first_error.empty() ? "" : ": ",
                       first_error);
  }
  try {
    durable_rename(tmp, out);
  } catch (const std::exception& e) {
    fs::remove(tmp, ec);
    return e.what();
  }
  return {};
}

}  // namespace pdamp::opt
