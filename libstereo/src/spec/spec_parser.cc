// The text grammar of spec.h: a tokenizer and a recursive-descent parser that records the span
// of every token so errors can point at it.
#include <cctype>
#include <set>

#include "stereo/core/spec.h"

namespace stereo {
namespace {

enum class TokenType { kWord, kQuoted, kOpen, kClose, kComma, kEquals, kArrow, kEnd };

struct Token {
  TokenType type = TokenType::kEnd;
  std::string value;  // unescaped for quoted strings
  SpecSpan span;
};

bool IsSpecial(char c) {
  return std::isspace(static_cast<unsigned char>(c)) || c == ',' || c == '(' || c == ')' ||
         c == '>' || c == '=' || c == '"' || c == '\'';
}

bool IsIdentifier(const std::string& word) {
  if (word.empty() || std::isdigit(static_cast<unsigned char>(word[0]))) return false;
  for (char c : word) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') return false;
  }
  return true;
}

std::vector<Token> Tokenize(const std::string& text) {
  std::vector<Token> tokens;
  size_t i = 0;
  while (i < text.size()) {
    const char c = text[i];
    if (std::isspace(static_cast<unsigned char>(c))) { ++i; continue; }
    Token t;
    t.span.position = i;
    if (c == '"' || c == '\'') {
      t.type = TokenType::kQuoted;
      size_t j = i + 1;
      bool closed = false;
      while (j < text.size()) {
        if (text[j] == '\\' && j + 1 < text.size()) { t.value += text[j + 1]; j += 2; continue; }
        if (text[j] == c) { closed = true; ++j; break; }
        t.value += text[j++];
      }
      if (!closed) throw SpecError("unterminated quoted string", text, {i, text.size() - i});
      t.span.length = j - i;
      i = j;
    } else if (IsSpecial(c)) {
      t.type = c == '(' ? TokenType::kOpen : c == ')' ? TokenType::kClose : c == ',' ? TokenType::kComma
             : c == '=' ? TokenType::kEquals : TokenType::kArrow;
      t.value = std::string(1, c);
      t.span.length = 1;
      ++i;
    } else {
      t.type = TokenType::kWord;
      size_t j = i;
      while (j < text.size() && !IsSpecial(text[j])) ++j;
      t.value = text.substr(i, j - i);
      t.span.length = j - i;
      i = j;
    }
    tokens.push_back(std::move(t));
  }
  Token end;
  end.span.position = text.size();
  tokens.push_back(end);
  return tokens;
}

class Parser {
 public:
  explicit Parser(const std::string& text) : text_(text), tokens_(Tokenize(text)) {}

  PipelineSpec Parse() {
    PipelineSpec spec;
    spec.text = text_;
    spec.name = text_;
    if (Peek().type == TokenType::kEnd) Fail("pipeline spec is empty", {0, text_.size()});
    const Token* last_arrow = nullptr;
    while (true) {
      const Token& t = Peek();
      if (t.type == TokenType::kEnd) Fail("trailing '>' with no stage after it", last_arrow->span);
      if (t.type == TokenType::kArrow) Fail("empty stage before '>'", t.span);
      spec.stages.push_back(ParseStage());
      const Token& after = Next();
      if (after.type == TokenType::kEnd) break;
      if (after.type == TokenType::kArrow) { last_arrow = &after; continue; }
      if (after.type == TokenType::kClose) Fail("unbalanced ')': no '(' is open here", after.span);
      Fail("expected '>' between stages, got '" + after.value + "'", after.span);
    }
    return spec;
  }

 private:
  const Token& Peek() const { return tokens_[index_]; }
  const Token& Next() {
    const Token& t = tokens_[index_];
    if (t.type != TokenType::kEnd) ++index_;
    return t;
  }
  [[noreturn]] void Fail(const std::string& message, SpecSpan span) const {
    throw SpecError(message, text_, span);
  }

  StageSpec ParseStage() {
    const Token& name = Next();
    if (name.type != TokenType::kWord) Fail("expected a stage name, got '" + name.value + "'", name.span);
    if (!IsIdentifier(name.value)) {
      Fail("invalid stage name '" + name.value + "' (letters, digits and '_' only)", name.span);
    }
    StageSpec stage;
    stage.name = name.value;
    stage.name_span = name.span;
    size_t end = name.span.position + name.span.length;
    if (Peek().type == TokenType::kOpen) {
      const Token& open = Next();
      const std::string unclosed = "unclosed '(' of stage '" + stage.name + "'";
      std::set<std::string> seen;
      if (Peek().type == TokenType::kClose) {
        end = Next().span.position + 1;
      } else {
        while (true) {
          const Token& key = Next();
          if (key.type == TokenType::kEnd) Fail(unclosed, open.span);
          if (key.type != TokenType::kWord || !IsIdentifier(key.value)) {
            Fail("expected an option name in stage '" + stage.name + "', got '" + key.value + "'", key.span);
          }
          const Token& equals = Next();
          if (equals.type == TokenType::kEnd) Fail(unclosed, open.span);
          if (equals.type != TokenType::kEquals) {
            Fail("expected '=' after option '" + key.value + "' of stage '" + stage.name + "'", equals.span);
          }
          const Token& value = Next();
          if (value.type == TokenType::kEnd) Fail(unclosed, open.span);
          if (value.type != TokenType::kWord && value.type != TokenType::kQuoted) {
            Fail("option '" + key.value + "' of stage '" + stage.name + "' has no value", value.span);
          }
          if (!seen.insert(key.value).second) {
            Fail("option '" + key.value + "' is given twice for stage '" + stage.name + "'", key.span);
          }
          stage.options.emplace_back(key.value, value.value);
          stage.key_spans.push_back(key.span);
          stage.value_spans.push_back(value.span);
          const Token& separator = Next();
          if (separator.type == TokenType::kEnd || separator.type == TokenType::kArrow) Fail(unclosed, open.span);
          if (separator.type == TokenType::kClose) { end = separator.span.position + 1; break; }
          if (separator.type != TokenType::kComma) {
            Fail("expected ',' or ')' after option '" + key.value + "', got '" + separator.value + "'",
                 separator.span);
          }
        }
      }
    }
    stage.span = {name.span.position, end - name.span.position};
    return stage;
  }

  const std::string& text_;
  std::vector<Token> tokens_;
  size_t index_ = 0;
};

bool NeedsQuotes(const std::string& value) {
  if (value.empty()) return true;
  for (char c : value) if (IsSpecial(c) || c == '\\') return true;
  return false;
}

}  // namespace

PipelineSpec ParsePipelineSpec(const std::string& text) { return Parser(text).Parse(); }

std::string PipelineSpec::ToString() const {
  std::string out;
  for (const StageSpec& stage : stages) {
    if (!out.empty()) out += " > ";
    out += stage.name;
    if (stage.options.empty()) continue;
    out += "(";
    for (size_t i = 0; i < stage.options.size(); ++i) {
      if (i > 0) out += ",";
      out += stage.options[i].first + "=";
      const std::string& v = stage.options[i].second;
      if (!NeedsQuotes(v)) { out += v; continue; }
      out += '"';
      for (char c : v) {
        if (c == '"' || c == '\\') out += '\\';
        out += c;
      }
      out += '"';
    }
    out += ")";
  }
  return out;
}

}  // namespace stereo
