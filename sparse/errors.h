// Error types of the host side. Layers below tools/ throw these; the svi
// command maps them to exit codes (InputError -> 2, everything else -> 1).
#pragma once

#include <cstdio>
#include <stdexcept>
#include <string>

namespace svi {

/// Bad input: a file or a field of it that cannot be accepted. The message
/// always names the file and the field so that a user can fix it.
class InputError : public std::runtime_error {
public:
    InputError(const std::string& file, const std::string& field, const std::string& message)
        : std::runtime_error(format(file, field, message)), file_(file), field_(field), message_(message) {}

    const std::string& file() const { return file_; }
    const std::string& field() const { return field_; }
    /// The message without the file and field in front.
    const std::string& message() const { return message_; }

private:
    static std::string format(const std::string& file, const std::string& field,
                              const std::string& message) {
        std::string s = file;
        if (!field.empty()) s += (s.empty() ? "" : ": ") + field;
        return s + ": " + message;
    }
    std::string file_, field_, message_;
};

/// Failure while working on valid input (disk full, read error, corrupt brick).
class IoError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A stored brick whose checksum does not match its payload.
class CorruptBrick : public IoError {
public:
    using IoError::IoError;
};

/// Input accepted with a doubt the user should hear of (a header field
/// contradicted by the data it describes): one line on stderr, naming the
/// file and the field like an InputError.
inline void warn(const std::string& file, const std::string& field, const std::string& message) {
    std::fprintf(stderr, "svi: warning: %s: %s: %s\n", file.c_str(), field.c_str(), message.c_str());
}

}  // namespace svi
