// Expectations on the messages of InputError, shared by the reader tests.
#pragma once

#include <gtest/gtest.h>

#include <exception>
#include <string>
#include <vector>

#include "plateau/error.hpp"

namespace plateau::testing {

/// The message of the InputError thrown by `f` (a test failure if none is thrown).
template <class F>
std::string input_error(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return {};
}

/// `msg` starts with `prefix` and contains every one of `parts`.
inline void expect_message(const std::string& msg, const std::string& prefix,
                           const std::vector<std::string>& parts) {
  EXPECT_TRUE(msg.starts_with(prefix)) << "message: " << msg << "\nexpected prefix: " << prefix;
  for (const auto& p : parts) {
    EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg << "\nmissing: " << p;
  }
}

}  // namespace plateau::testing
