#pragma once
/// \file
/// Escaping of text put into the XML (.vtu, .vtp, .pvd) and JSON (summary.json) files
/// that trackbed writes: names and file names are the user's, and may hold any
/// character.

#include <array>
#include <string>
#include <string_view>
#include <utility>

namespace trackbed::core {

/// `s` with & < > " replaced by their XML entities (for attribute values and text).
[[nodiscard]] inline std::string xml_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out.push_back(c);
    }
  }
  return out;
}

/// The inverse of xml_escape: the four entities it writes back to their characters;
/// any other '&' is kept as it is.
[[nodiscard]] inline std::string xml_unescape(std::string_view s) {
  static constexpr std::array<std::pair<std::string_view, char>, 4> kEntities{
      {{"&amp;", '&'}, {"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'}}};
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out.push_back(s[i]);
      continue;
    }
    bool known = false;
    for (const auto& [entity, c] : kEntities) {
      if (s.substr(i, entity.size()) == entity) {
        out.push_back(c);
        i += entity.size() - 1;
        known = true;
        break;
      }
    }
    if (!known) out.push_back('&');
  }
  return out;
}

/// `s` as the contents of a JSON string (without the quotes): " and \ escaped, a newline
/// as \n, the other control characters below U+0020 as \u00XX; all else (UTF-8
/// included) as it is.
[[nodiscard]] inline std::string json_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          constexpr std::string_view kHex = "0123456789abcdef";
          out += "\\u00";
          out.push_back(kHex[static_cast<unsigned char>(c) >> 4]);
          out.push_back(kHex[static_cast<unsigned char>(c) & 0xFu]);
        } else {
          out.push_back(c);
        }
    }
  }
  return out;
}

}  // namespace trackbed::core
