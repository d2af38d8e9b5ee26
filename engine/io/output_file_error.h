#pragma once
// The error of the engine's output files (case HDF5 file, XDMF side file). Its message names the
// file, what was being done, and, for a failed HDF5 call, HDF5's own innermost reason.
#include <stdexcept>

namespace triax {

class OutputFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace triax
