// Error handling: project code returns absl::Status / absl::StatusOr<T> with messages a user
// can act on. These macros keep the happy path readable.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define LESSMAP_CONCAT_INNER(a, b) a##b
#define LESSMAP_CONCAT(a, b) LESSMAP_CONCAT_INNER(a, b)

// Returns from the current function if `expr` (an absl::Status) is not OK.
#define RETURN_IF_ERROR(expr)                     \
  do {                                            \
    const ::absl::Status _lessmap_st = (expr);    \
    if (!_lessmap_st.ok()) return _lessmap_st;    \
  } while (0)

// `lhs = value of rexpr` or return its error status.
#define ASSIGN_OR_RETURN(lhs, rexpr) \
  ASSIGN_OR_RETURN_IMPL(LESSMAP_CONCAT(_lessmap_so_, __LINE__), lhs, rexpr)
#define ASSIGN_OR_RETURN_IMPL(tmp, lhs, rexpr) \
  auto tmp = (rexpr);                          \
  if (!tmp.ok()) return tmp.status();          \
  lhs = std::move(tmp).value()
