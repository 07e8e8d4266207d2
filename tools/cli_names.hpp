#pragma once
// The one map from library option fields to the command line's flags. Libraries
// name what was wrong in their own terms ("BinarizeOptions::level = 1.5: expected
// ..."); the program prints messages through to_cli_terms so that the user reads
// the flag they typed ("--level 1.5: expected ...").
#include <string>

namespace shakelab::tools {

// Replaces every "Struct::field = " by "--flag " and every other "Struct::field"
// by "--flag", for the fields of the table in cli_names.cpp.
std::string to_cli_terms(std::string message);

// PIV options are named bare at the start of PivOptions::validate messages
// ("overlap 1.2: ..."): replaces such a leading name by its flag.
std::string piv_message_to_cli_terms(const std::string& message);

}  // namespace shakelab::tools
