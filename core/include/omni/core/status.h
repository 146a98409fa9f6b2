#pragma once
// Status and Result<T>: the error channel of every OmniKit library. Libraries never throw across
// their boundary and never exit(); they return a Status (or a Result holding a value or a Status)
// whose message names the file, field or value that was wrong.

#include <cassert>
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace omni {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,   // A value is out of range or malformed (a bad option, a bad CSV cell).
  kNotFound,          // A file, key, topic or camera does not exist.
  kParseError,        // A file exists but its content does not follow its format.
  kIoError,           // Reading or writing failed at the operating-system level.
  kOutOfRange,        // An index or time outside what is available.
  kFailedPrecondition,// The call is not valid in the object's current state.
  kDataLoss,          // Data was damaged or truncated (CRC mismatch, cut-off file).
  kUnimplemented,     // A feature is recognised but not supported (an unknown camera model).
  kInternal,          // A bug: an invariant did not hold.
  kCancelled,         // The work was stopped on request (a signal, a cancel command).
};

const char* ToString(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // "InvalidArgument: <message>", or "OK".
  std::string ToString() const;

  // Returns a copy whose message is "<context>: <message>", for adding the file or field name
  // as an error travels up. An OK status stays OK.
  // "context: message" (unless the message already starts with "context:").
  Status WithContext(const std::string& context) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgumentError(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status NotFoundError(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status ParseError(std::string m) { return {StatusCode::kParseError, std::move(m)}; }
inline Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
inline Status OutOfRangeError(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
inline Status FailedPreconditionError(std::string m) {
  return {StatusCode::kFailedPrecondition, std::move(m)};
}
inline Status DataLossError(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
inline Status UnimplementedError(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
inline Status InternalError(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
inline Status CancelledError(std::string m) { return {StatusCode::kCancelled, std::move(m)}; }

// Holds either a value of type T or a non-OK Status. Accessing the value of an error Result is a
// programmer error (asserted in debug builds).
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design, like absl::StatusOr.
  Result(Status status) : status_(std::move(status)) {  // NOLINT
    assert(!status_.ok() && "Result constructed from an OK status without a value");
    if (status_.ok()) status_ = InternalError("Result constructed from an OK status");
  }

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  T& value() & {
    assert(ok());
    return *value_;
  }
  const T& value() const& {
    assert(ok());
    return *value_;
  }
  T&& value() && {
    assert(ok());
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace omni

// Returns early from a function returning Status or Result<T> when `expr` is not OK.
#define OMNI_RETURN_IF_ERROR(expr)               \
  do {                                           \
    ::omni::Status omni_status_ = (expr);        \
    if (!omni_status_.ok()) return omni_status_; \
  } while (false)

#define OMNI_CONCAT_INNER_(a, b) a##b
#define OMNI_CONCAT_(a, b) OMNI_CONCAT_INNER_(a, b)
// OMNI_ASSIGN_OR_RETURN(auto x, MakeX()); declares x from the Result's value or returns its Status.
#define OMNI_ASSIGN_OR_RETURN(lhs, expr) \
  OMNI_ASSIGN_OR_RETURN_IMPL_(OMNI_CONCAT_(omni_result_, __LINE__), lhs, expr)
#define OMNI_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                                \
  if (!tmp.ok()) return tmp.status();               \
  lhs = std::move(tmp).value()
