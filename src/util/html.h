#pragma once
// Text for HTML reports (calibration, study, batch summary).
#include <string>

namespace reefmesh {

// `text` with & < > " ' escaped, safe inside element content and quoted attribute values.
std::string HtmlEscape(const std::string& text);

}  // namespace reefmesh
