// Pipeline specs: a pipeline written as text or as a YAML/JSON file, and named presets.
//
// Text grammar (whitespace between tokens is ignored):
//
//   spec    := stage ( '>' stage )*
//   stage   := name [ '(' [ option ( ',' option )* ] ')' ]
//   option  := key '=' value
//   name    := identifier: letters, digits and '_', not starting with a digit
//   key     := identifier
//   value   := bare word (any run of characters other than whitespace , ( ) > = " ')
//              | "double quoted" | 'single quoted'   (backslash escapes the quote and itself)
//
//   census(w=9,h=7) > sgm(paths=8) > wta(subpixel=parabola) > lr_check > fill > median(k=3)
//
// A spec that is exactly the name of a preset (see PresetRegistry) expands to the preset's text.
//
// File form (".yaml"/".yml": the YAML subset below; ".json": strict JSON, RFC 8259): a top-level
// map with
//
//   stages:                  # required: a sequence; each element is either
//     - census: {w: 9, h: 7} #   a one-key map  stage-name: {option: value, ...}
//     - sgm: {paths: 8}
//     - wta                  #   or a bare stage name
//   min_disp: 0              # optional: the pipeline's own disparity range [min_disp, max_disp)
//   max_disp: 64             # optional; the CLI's --min-disp/--max-disp override both
//
// `stages` may also be a single string holding a text spec (stages: "census > sgm > wta").
// JSON: {"stages": [{"census": {"w": 9, "h": 7}}, "wta"], "max_disp": 64}. Stage names and option
// keys are identifiers; option values are numbers, strings or true/false (read as 1/0); a stage
// with no options may be written `- wta`, `- wta:`, `- wta: {}` or `- wta: []`. min_disp/max_disp
// are unquoted integers (or null / absent).
//
// The YAML subset (the files are read by our own small reader, never by a general YAML library):
//   - an optional first line `%YAML:1.0` / `%YAML 1.2` and an optional `---` line; one document;
//   - `# comments` (after a space or at a line start) and blank lines anywhere;
//   - block maps `key: value` and block sequences `- item`, nested by indentation with spaces
//     only (a tab in indentation is an error); a sequence may sit at its key's indentation;
//   - flow maps `{k: v, ...}` and flow sequences `[a, b]`, which may span lines (so JSON is also
//     accepted); in flow maps a plain key needs a space after its ':';
//   - plain scalars, "double-quoted" (escapes \" \\ \/ \n \t \r) and 'single-quoted' ('' is a
//     quote) scalars, each on one line; true/false/True/FALSE..., null/~ or nothing for null.
// Not supported (an error naming the construct): anchors/aliases, tags, block scalars (| >),
// explicit keys (?), multi-line plain or quoted scalars, several documents. Duplicate keys are
// errors in both formats, as are trailing commas in JSON.
// Limits: 1 MiB per file, 32 levels of nesting; control characters other than tab, CR and LF are
// rejected, and CR only as part of CRLF. Every syntax error is a FormatError
// "'path':LINE:COL: what was expected" (columns count bytes from 1).
//
// Every mistake throws SpecError, whose what() shows the spec with carets under the offending
// token, e.g.
//
//   unknown option 'paht' for stage 'sgm' (options: paths, p1, p2, adaptive_p2)
//     census(w=9,h=7) > sgm(paht=8) > wta
//                           ^^^^
//
// Specs loaded from a file are shown in their canonical text form (PipelineSpec::ToString()),
// prefixed with the file name.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"

namespace stereo {

// A span of PipelineSpec::text (byte offsets).
struct SpecSpan {
  size_t position = 0;
  size_t length = 0;
};

struct StageSpec {
  std::string name;
  OptionList options;           // in the order written
  SpecSpan name_span;           // the name token
  SpecSpan span;                // the whole stage, name through ')'
  std::vector<SpecSpan> key_spans, value_spans;  // parallel to options
};

struct PipelineSpec {
  std::vector<StageSpec> stages;
  std::optional<int> min_disparity, max_disparity;  // the spec's own range, if it states one
  std::string text;    // the text that every span refers to
  std::string source;  // the file it came from, or empty
  std::string name;    // a label for tables: the preset name, the file name, or the text itself

  // Canonical text: "census(w=9,h=7) > sgm(paths=8) > wta"; values quoted when needed.
  std::string ToString() const;
};

// A spec mistake, with the position of the offending token in `text`.
class SpecError : public InvalidArgument {
 public:
  SpecError(const std::string& message, const std::string& text, SpecSpan span,
            const std::string& source = "");
  const std::string& message() const { return message_; }  // without the caret lines
  const std::string& text() const { return text_; }
  SpecSpan span() const { return span_; }

 private:
  std::string message_, text_;
  SpecSpan span_;
};

// Parses the text grammar above. Throws SpecError on syntax errors (unbalanced parentheses,
// empty stage, trailing '>', missing '=' or value, duplicate option, unterminated quote).
PipelineSpec ParsePipelineSpec(const std::string& text);

// Reads a YAML/JSON spec file (schema above). Throws IoError when the file cannot be read,
// InvalidArgument for another extension, FormatError (naming the file, line, column and element,
// e.g. "'p.yaml':4:5: stages[2] must be a stage name or ...") when the content is not valid
// YAML/JSON, is over the limits or does not follow the schema, and SpecError (prefixed with the file) for a text-form `stages`
// string with a syntax error. Stage/option mistakes surface later, in BuildPipeline.
PipelineSpec LoadPipelineSpecFile(const std::string& path);

// Creates every stage from `registry` and checks the stage order (Pipeline::Validate). Throws
// SpecError with the caret under the unknown stage (with a did-you-mean), the unknown option key,
// the bad value, the stage whose IsValid() failed, or the stage whose inputs are missing.
Pipeline BuildPipeline(const PipelineSpec& spec, const StageRegistry& registry);

// Named specs, e.g. "sgm" -> "census > sgm(paths=8) > wta(...) > ...".
struct Preset {
  std::string name;
  std::string spec;         // text form
  std::string description;  // one line
};

class PresetRegistry {
 public:
  static PresetRegistry& Global();
  // Throws InvalidArgument if the name is taken, SpecError if `spec` does not parse.
  void Add(const std::string& name, const std::string& spec, const std::string& description);
  const Preset* Find(const std::string& name) const;  // nullptr if unknown
  std::vector<Preset> List() const;                   // sorted by name

 private:
  std::vector<Preset> presets_;
};

// What the CLI's -p accepts: a preset name, a .yaml/.yml/.json file, or a text spec (in that
// order of precedence; a file is recognised by its extension).
PipelineSpec ResolvePipelineSpec(const std::string& argument,
                                 const PresetRegistry& presets = PresetRegistry::Global());

// The CLI's --weights FILE: sets weights=FILE on the spec's one learned stage (a registered stage
// with a `weights` option). No-op for an empty path. Throws InvalidArgument when the spec has no
// learned stage, more than one, or one whose spec already names a different file.
PipelineSpec ApplyWeightsOption(PipelineSpec spec, const std::string& weights, const StageRegistry& registry);
// Stages of `spec` that take a weights file.
int CountLearnedStages(const PipelineSpec& spec, const StageRegistry& registry);

// Splits on `separator` only outside parentheses and quotes, trimming whitespace around each
// piece: "census(w=9,h=7) > wta, sad" -> {"census(w=9,h=7) > wta", "sad"}.
std::vector<std::string> SplitTopLevel(const std::string& text, char separator);

}  // namespace stereo
