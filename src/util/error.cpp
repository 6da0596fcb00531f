#include "plateau/error.hpp"

#include <sstream>

namespace plateau {

void assertion_failed(const char* expr, const char* file, int line, const std::string& msg) {
  std::ostringstream os;
  os << "internal error at " << file << ":" << line << ": assertion `" << expr << "` failed";
  if (!msg.empty()) os << ": " << msg;
  throw std::logic_error(os.str());
}

}  // namespace plateau
