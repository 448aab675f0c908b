// TOML value text: the one formatter of numbers and strings for what the
// program writes as TOML (the resolved scene of host/scene/scene.hpp, the
// --set overrides and messages of host/app/sweep.cpp) and for numbers in
// messages and names.
#pragma once

#include <string>
#include <string_view>

namespace spheroshear {

// Shortest decimal text that reads back as exactly x (std::to_chars: "1e-05",
// "0.8", "40"); for messages and names, not always a TOML float.
std::string shortest(double x);

// x as a TOML float that reads back as exactly x, and as a float: shortest
// digits, "10.0" rather than "10", the exponent without '+' or leading zeros
// ("1e-5", "1e20"); "nan", "inf" and "-inf" for the non-finite values.
std::string toml_float(double x);

// The same float with std::to_chars' exponent ("1e-05", "1e+06"), also valid
// TOML: the spelling sweep.json has always held for swept arrays, kept so
// that the files of an existing sweep do not change.
std::string toml_float_to_chars_exponent(double x);

// s as a TOML basic string: quoted, with '"' and '\' escaped, the control
// characters that have a short escape (\b \t \n \f \r) written so and the
// others as \u00XX. Bytes from 0x80 pass through: the caller keeps the text
// UTF-8 (TOML requires it).
std::string toml_string(std::string_view s);

// TOML text must be UTF-8 (toml++ rejects anything else), so a string that
// reaches the resolved scene must be valid UTF-8 too, or the resolved scene
// (RUN_DIR/scene.toml, the checkpoint's copy that resume parses) would not
// parse again. Overlong forms, surrogates and code points past U+10FFFF are
// invalid, as in toml++.
bool valid_utf8(std::string_view s);

}  // namespace spheroshear
