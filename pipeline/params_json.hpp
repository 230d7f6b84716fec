#pragma once
// Every setting a user can reach, as one JSON document (`hvs params` prints the defaults; `--params FILE` on
// verify, recognize and serve reads one): the verdict thresholds and depth tolerances (`verify`), the scene
// terms (`scene`), the scene search (`search`) and recognition (`recognize`), with the nested names of the
// params structs (verify/verdict.hpp, render/evidence.hpp, verify/scene.hpp, verify/search.hpp,
// pipeline/recognize.hpp and the match/ structs they hold). Units are in the names (_m metres, _px pixels,
// _rad radians, _per_m2 1/m^2) or, for the few without, beside the field in its header.
//
// A file may hold any part of the document: what it leaves out keeps its default. An unknown name (a typo) or
// a value of the wrong type is an error naming the field ("recognize.cluster.tolerance_m: expected a number"),
// and so is a value out of range (the structs' validate()).
#include <nlohmann/json.hpp>
#include <string>

#include "pipeline/recognize.hpp"

namespace hvs::pipeline {

/// The whole document of `settings` (every field, the defaults where nothing was changed).
nlohmann::json settings_json(const RecognizeSettings& settings);

/// Reads `doc` over `settings` (fields it leaves out keep their value), then validates the result. Errors are
/// InvalidArgument and name the field; `settings` is left unchanged on error.
Status apply_settings_json(const nlohmann::json& doc, RecognizeSettings& settings);

/// A --params file: JSON as above. Errors name the file, then the field.
Result<RecognizeSettings> load_settings(const std::string& path, const RecognizeSettings& base = {});

}  // namespace hvs::pipeline
