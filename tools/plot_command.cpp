#include "plot_command.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include <unistd.h>

namespace ipwalk {

CLI::App* add_plot_command(CLI::App& app) {
  CLI::App* plot = app.add_subcommand(
      "plot", "Figures (matplotlib): KIND one of tables, returnmap, verdict, trajectories, front, switching, robustness; "
              "`ipwalk plot --help` or `ipwalk plot KIND --help` for the arguments");
  plot->prefix_command();  // everything after `plot` goes to the Python module
  plot->set_help_flag();   // ... including --help
  return plot;
}

int run_plot(const CLI::App& plot_command) {
#if defined(IPWALK_PYTHON) && defined(IPWALK_PYTHONPATH)
  std::string path = IPWALK_PYTHONPATH;
  if (const char* old = std::getenv("PYTHONPATH"); old && *old) path += std::string(":") + old;
  setenv("PYTHONPATH", path.c_str(), 1);
  setenv("MPLBACKEND", "Agg", 1);  // headless
  std::vector<std::string> args = {IPWALK_PYTHON, "-m", "ipwalk.plot"};
  for (const std::string& a : plot_command.remaining()) args.push_back(a);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  execv(IPWALK_PYTHON, argv.data());
  std::cerr << "ipwalk: error: plot: cannot run " << IPWALK_PYTHON << ": " << std::strerror(errno) << "\n";
  return 2;
#else
  (void)plot_command;
  std::cerr << "ipwalk: error: plot: this ipwalk was built without the Python module (pybind11 not found; "
               "run tools/setup.sh and configure again)\n";
  return 2;
#endif
}

}  // namespace ipwalk
