#include "dataio/bvh.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string_view>
#include <system_error>
#include <unordered_set>

#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk {

namespace {

// Deeper hierarchies than kMaxSkeletonDepth are rejected instead of risking the stack.
constexpr int kMaxDepth = kMaxSkeletonDepth;

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

bool StartsWithBom(std::string_view text) {
  return text.size() >= 3 && static_cast<unsigned char>(text[0]) == 0xEF &&
         static_cast<unsigned char>(text[1]) == 0xBB && static_cast<unsigned char>(text[2]) == 0xBF;
}

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    char x = a[i];
    char y = b[i];
    if (x >= 'A' && x <= 'Z') x = static_cast<char>(x - 'A' + 'a');
    if (y >= 'A' && y <= 'Z') y = static_cast<char>(y - 'A' + 'a');
    if (x != y) return false;
  }
  return true;
}

// Whitespace-separated tokens of BVH text with line numbers (1-based; LF ends a line, CR is
// whitespace, so CRLF and LF files read the same).
class Lexer {
 public:
  Lexer(std::string_view text, const std::string& source) : text_(text), source_(source) {
    if (StartsWithBom(text_)) pos_ = 3;
  }

  [[noreturn]] void Fail(int line, const std::string& message) const {
    throw Error(source_ + ":" + std::to_string(line) + ": " + message);
  }
  [[noreturn]] void Fail(const std::string& message) const { Fail(line_, message); }

  // Skips whitespace and newlines; true if a token follows.
  bool SkipToToken() {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') {
        ++line_;
      } else if (!IsSpace(c)) {
        return true;
      }
      ++pos_;
    }
    return false;
  }

  // Next token; empty at the end of the text. token_line() is the token's line.
  std::string_view Next() {
    if (!SkipToToken()) {
      token_line_ = line_;
      return {};
    }
    token_line_ = line_;
    const size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n' && !IsSpace(text_[pos_])) ++pos_;
    return text_.substr(start, pos_ - start);
  }

  // Next token, which must exist; `what` names what was expected.
  std::string_view Expect(const char* what) {
    std::string_view token = Next();
    if (token.empty()) Fail("unexpected end of file, expected " + std::string(what));
    return token;
  }

  // The rest of the current line, trimmed (a joint name may contain spaces).
  std::string_view RestOfLine() {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) ++pos_;
    const size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    size_t end = pos_;
    while (end > start && IsSpace(text_[end - 1])) --end;
    return text_.substr(start, end - start);
  }

  double ParseDouble(std::string_view token, const char* what) const {
    double value = 0.0;
    if (!ParseNumber(token, &value)) {
      Fail(token_line_, std::string(what) + " '" + std::string(token) + "' is not a number");
    }
    if (!std::isfinite(value)) {
      Fail(token_line_, std::string(what) + " '" + std::string(token) + "' is not finite");
    }
    if (!FitsFloat32(value)) Fail(token_line_, BeyondFloat32(what, token));
    return value;
  }

  // Feature streams and model files hold float32: larger finite values are refused at once.
  static std::string BeyondFloat32(const char* what, std::string_view token) {
    return std::string(what) + " '" + std::string(token) +
           "' is beyond the float32 range (|v| > 3.4e38)";
  }

  static bool ParseNumber(std::string_view token, double* value) {
    const char* first = token.data();
    const char* last = token.data() + token.size();
    if (first != last && *first == '+') ++first;
    const auto [end, error] = std::from_chars(first, last, *value);
    return error == std::errc() && end == last && first != last;
  }

  // True if another token follows on the current line.
  bool MoreOnLine() const {
    size_t pos = pos_;
    while (pos < text_.size() && IsSpace(text_[pos])) ++pos;
    return pos < text_.size() && text_[pos] != '\n';
  }

  int token_line() const { return token_line_; }
  int line() const { return line_; }
  size_t pos() const { return pos_; }
  size_t remaining() const { return text_.size() - pos_; }
  std::string_view text() const { return text_; }

 private:
  std::string_view text_;
  const std::string& source_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
};

bool ParseChannelName(std::string_view name, Channel* channel) {
  if (name.size() < 2) return false;
  const char axis = name[0];
  if (axis == 'X' || axis == 'x') {
    channel->axis = 0;
  } else if (axis == 'Y' || axis == 'y') {
    channel->axis = 1;
  } else if (axis == 'Z' || axis == 'z') {
    channel->axis = 2;
  } else {
    return false;
  }
  const std::string_view kind = name.substr(1);
  if (EqualsIgnoreCase(kind, "rotation")) {
    channel->is_rotation = true;
  } else if (EqualsIgnoreCase(kind, "position")) {
    channel->is_rotation = false;
  } else {
    return false;
  }
  return true;
}

class HierarchyParser {
 public:
  HierarchyParser(Lexer* lexer, Skeleton* skeleton) : lexer_(*lexer), skeleton_(*skeleton) {}

  // Reads from HIERARCHY up to and including the MOTION keyword.
  void Parse() {
    const std::string_view first = lexer_.Next();
    if (first != "HIERARCHY") {
      lexer_.Fail(lexer_.token_line(),
                  first.empty() ? "empty file, expected HIERARCHY"
                                : "expected HIERARCHY, found '" + std::string(first) + "'");
    }
    while (true) {
      const std::string_view token = lexer_.Next();
      if (token.empty()) {
        if (skeleton_.joints.empty()) lexer_.Fail("unexpected end of file, expected ROOT");
        lexer_.Fail("unexpected end of file, expected MOTION");
      }
      if (token == "ROOT") {
        ParseJoint(-1, 0);
      } else if (token == "MOTION") {
        if (skeleton_.joints.empty()) lexer_.Fail(lexer_.token_line(), "MOTION before any ROOT");
        return;
      } else if (token == "}") {
        lexer_.Fail(lexer_.token_line(), "'}' without a matching '{'");
      } else {
        lexer_.Fail(lexer_.token_line(),
                    "expected ROOT or MOTION, found '" + std::string(token) + "'");
      }
    }
  }

 private:
  void ParseJoint(int parent, int depth) {
    const int keyword_line = lexer_.token_line();
    if (depth > kMaxDepth) lexer_.Fail(keyword_line, "hierarchy deeper than 512 joints");
    std::string_view name_line = lexer_.RestOfLine();
    bool brace_on_name_line = false;
    if (!name_line.empty() && name_line.back() == '{') {
      brace_on_name_line = true;
      name_line.remove_suffix(1);
      while (!name_line.empty() && IsSpace(name_line.back())) name_line.remove_suffix(1);
    }
    if (name_line.empty()) lexer_.Fail(keyword_line, "joint without a name");
    const std::string name(name_line);
    // E.g. "ROOT Hips{{": the one brace is taken, the name "Hips{" could not be written back.
    if (const char* problem = JointNameProblem(name)) {
      lexer_.Fail(keyword_line, "joint name '" + Printable(name) + "' " + problem);
    }
    if (!names_.insert(name).second) {
      lexer_.Fail(keyword_line, "duplicated joint name '" + name + "'");
    }
    const int index = skeleton_.joint_count();
    skeleton_.joints.emplace_back();
    skeleton_.joints[index].name = name;
    skeleton_.joints[index].parent = parent;
    if (!brace_on_name_line) {
      const std::string_view brace = lexer_.Expect("'{'");
      if (brace != "{") {
        lexer_.Fail(lexer_.token_line(),
                    "expected '{' after joint '" + name + "', found '" + std::string(brace) + "'");
      }
    }
    bool have_offset = false;
    bool have_channels = false;
    while (true) {
      const std::string_view token = lexer_.Next();
      if (token.empty()) {
        lexer_.Fail("unexpected end of file: '{' of joint '" + name + "' (line " +
                    std::to_string(keyword_line) + ") is never closed");
      }
      if (token == "}") break;
      if (token == "OFFSET") {
        if (have_offset) lexer_.Fail(lexer_.token_line(), "second OFFSET in joint '" + name + "'");
        skeleton_.joints[index].offset = ParseOffset();
        have_offset = true;
      } else if (token == "CHANNELS") {
        if (have_channels) {
          lexer_.Fail(lexer_.token_line(), "second CHANNELS in joint '" + name + "'");
        }
        skeleton_.joints[index].channels = ParseChannels(name);
        have_channels = true;
      } else if (token == "JOINT") {
        ParseJoint(index, depth + 1);
      } else if (token == "End") {
        const std::string_view site = lexer_.Expect("'Site'");
        if (site != "Site") {
          lexer_.Fail(lexer_.token_line(),
                      "expected 'End Site', found 'End " + std::string(site) + "'");
        }
        if (skeleton_.joints[index].end_site) {
          lexer_.Fail(lexer_.token_line(), "second End Site in joint '" + name + "'");
        }
        skeleton_.joints[index].end_site = ParseEndSite();
      } else if (token == "MOTION" || token == "ROOT") {
        lexer_.Fail(lexer_.token_line(), "unbalanced braces: " + std::string(token) +
                                             " inside joint '" + name + "' (opened at line " +
                                             std::to_string(keyword_line) + ")");
      } else {
        lexer_.Fail(lexer_.token_line(),
                    "unexpected '" + std::string(token) + "' in joint '" + name + "'");
      }
    }
    if (!have_offset) lexer_.Fail(lexer_.token_line(), "joint '" + name + "' has no OFFSET");
  }

  Eigen::Vector3d ParseOffset() {
    Eigen::Vector3d offset;
    const int line = lexer_.token_line();
    for (int i = 0; i < 3; ++i) {
      const std::string_view token = lexer_.Expect("an OFFSET value");
      if (lexer_.token_line() != line) lexer_.Fail(line, "OFFSET needs 3 values");
      offset[i] = lexer_.ParseDouble(token, "OFFSET value");
    }
    if (lexer_.MoreOnLine()) lexer_.Fail(line, "OFFSET has more than 3 values");
    return offset;
  }

  std::vector<Channel> ParseChannels(const std::string& joint_name) {
    const int line = lexer_.token_line();
    const std::string_view count_token = lexer_.Expect("a channel count");
    int count = -1;
    const auto [end, error] =
        std::from_chars(count_token.data(), count_token.data() + count_token.size(), count);
    if (error != std::errc() || end != count_token.data() + count_token.size() || count < 0 ||
        count > kMaxChannelsPerJoint || lexer_.token_line() != line) {
      lexer_.Fail(line, "bad channel count '" + std::string(count_token) + "' for joint '" +
                            joint_name + "' (0 to 6)");
    }
    std::vector<Channel> channels;
    for (int i = 0; i < count; ++i) {
      const std::string_view token = lexer_.Next();
      if (token.empty() || lexer_.token_line() != line) {
        lexer_.Fail(line, "CHANNELS " + std::to_string(count) + " lists only " + std::to_string(i) +
                              " channel names");
      }
      Channel channel;
      if (!ParseChannelName(token, &channel)) {
        lexer_.Fail(line, "unknown channel name '" + std::string(token) + "'");
      }
      for (const Channel& other : channels) {
        if (other.is_rotation == channel.is_rotation && other.axis == channel.axis) {
          lexer_.Fail(line, "channel '" + std::string(token) + "' listed twice");
        }
      }
      channels.push_back(channel);
    }
    if (lexer_.MoreOnLine()) {
      lexer_.Fail(line, "CHANNELS " + std::to_string(count) + " lists more channel names");
    }
    return channels;
  }

  Eigen::Vector3d ParseEndSite() {
    const int line = lexer_.token_line();
    if (lexer_.Expect("'{'") != "{")
      lexer_.Fail(lexer_.token_line(), "expected '{' after End Site");
    if (lexer_.Expect("OFFSET") != "OFFSET") {
      lexer_.Fail(lexer_.token_line(), "expected OFFSET in End Site");
    }
    const Eigen::Vector3d offset = ParseOffset();
    const std::string_view close = lexer_.Next();
    if (close != "}") {
      lexer_.Fail(close.empty() ? lexer_.line() : lexer_.token_line(),
                  "End Site (line " + std::to_string(line) + ") is not closed by '}'");
    }
    return offset;
  }

  Lexer& lexer_;
  Skeleton& skeleton_;
  std::unordered_set<std::string> names_;
};

// "Frames:" and "Frame Time:" may be separated from their values by spaces or a TAB, or not
// at all ("Frames:128").
std::string_view ValueAfterLabel(Lexer& lexer, std::string_view token, std::string_view label) {
  if (token.size() > label.size()) return token.substr(label.size());
  const int line = lexer.token_line();
  const std::string_view value = lexer.Next();
  if (value.empty() || lexer.token_line() != line) {
    lexer.Fail(line, "'" + std::string(label) + "' has no value");
  }
  return value;
}

void ParseMotion(Lexer& lexer, Motion& motion) {
  const int channel_count = motion.skeleton.channel_count();
  const int motion_line = lexer.token_line();
  if (channel_count == 0) lexer.Fail(motion_line, "the skeleton has no channels");

  std::string_view token = lexer.Next();
  if (token.substr(0, 7) != "Frames:") {
    lexer.Fail(lexer.token_line(), token.empty()
                                       ? "missing 'Frames:' after MOTION"
                                       : "expected 'Frames:', found '" + std::string(token) + "'");
  }
  const int frames_line = lexer.token_line();
  const std::string_view frames_token = ValueAfterLabel(lexer, token, "Frames:");
  uint64_t frames = 0;
  const auto [frames_end, frames_error] =
      std::from_chars(frames_token.data(), frames_token.data() + frames_token.size(), frames);
  if (frames_error != std::errc() || frames_end != frames_token.data() + frames_token.size()) {
    lexer.Fail(frames_line, "bad frame count '" + std::string(frames_token) + "'");
  }
  if (frames == 0) lexer.Fail(frames_line, "zero frames");

  token = lexer.Next();
  const int time_line = lexer.token_line();
  std::string_view time_label = lexer.Next();
  if (token != "Frame" || time_label.substr(0, 5) != "Time:" || lexer.token_line() != time_line) {
    lexer.Fail(time_line, "expected 'Frame Time:'");
  }
  const std::string_view time_token = ValueAfterLabel(lexer, time_label, "Time:");
  const double frame_time = lexer.ParseDouble(time_token, "Frame Time");
  if (!(frame_time > 0.0)) lexer.Fail(time_line, "Frame Time must be > 0");

  // Every value takes at least one character and one separator: a count the remaining text
  // cannot hold is rejected before anything is allocated.
  const uint64_t min_bytes_per_frame = 2 * static_cast<uint64_t>(channel_count);
  if (frames > (lexer.remaining() + 1) / min_bytes_per_frame || frames > INT32_MAX) {
    lexer.Fail(frames_line, "Frames: " + std::to_string(frames) +
                                " is more than the rest of the file can hold (truncated motion?)");
  }
  motion.frame_time = frame_time;
  motion.frame_count = static_cast<int>(frames);
  motion.values.resize(frames * static_cast<uint64_t>(channel_count));

  // The Frame Time line must end after its value.
  std::string_view text = lexer.text();
  if (lexer.MoreOnLine()) lexer.Fail(time_line, "unexpected text after the Frame Time value");
  size_t pos = lexer.pos();
  int line = lexer.line();

  double* out = motion.values.data();
  for (uint64_t f = 0; f < frames; ++f) {
    // Blank lines between motion lines are skipped.
    while (true) {
      while (pos < text.size() && IsSpace(text[pos])) ++pos;
      if (pos < text.size() && text[pos] == '\n') {
        ++pos;
        ++line;
        continue;
      }
      break;
    }
    if (pos >= text.size()) {
      lexer.Fail(line, "truncated motion: Frames: " + std::to_string(frames) + " but only " +
                           std::to_string(f) + " motion lines");
    }
    int count = 0;
    while (true) {
      while (pos < text.size() && IsSpace(text[pos])) ++pos;
      if (pos >= text.size() || text[pos] == '\n') break;
      const size_t start = pos;
      while (pos < text.size() && text[pos] != '\n' && !IsSpace(text[pos])) ++pos;
      if (count == channel_count) {
        lexer.Fail(line, "motion line has more than " + std::to_string(channel_count) + " values");
      }
      const std::string_view value_token = text.substr(start, pos - start);
      double value = 0.0;
      if (!Lexer::ParseNumber(value_token, &value)) {
        lexer.Fail(line, "motion value '" + std::string(value_token) + "' is not a number");
      }
      if (!std::isfinite(value)) {
        lexer.Fail(line, "motion value '" + std::string(value_token) + "' is not finite");
      }
      if (!FitsFloat32(value)) lexer.Fail(line, Lexer::BeyondFloat32("motion value", value_token));
      *out++ = value;
      ++count;
    }
    if (count != channel_count) {
      lexer.Fail(line, "motion line has " + std::to_string(count) + " values, expected " +
                           std::to_string(channel_count));
    }
    if (pos < text.size()) {  // the '\n'
      ++pos;
      ++line;
    }
  }
  // Decision (docs/conventions.md): text after the announced frames is an error, not ignored.
  while (pos < text.size()) {
    if (text[pos] == '\n') {
      ++line;
    } else if (!IsSpace(text[pos])) {
      lexer.Fail(line, "motion lines beyond Frames: " + std::to_string(frames));
    }
    ++pos;
  }
}

// Appends `value` in fixed point with 6 decimals; "-0.000000" becomes "0.000000".
void AppendFixed6(std::string& out, double value) {
  char buffer[400];
  const auto [end, error] =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed, 6);
  if (error != std::errc()) throw Error("BVH writer: cannot format value");
  std::string_view text(buffer, end - buffer);
  if (text == "-0.000000") text = "0.000000";
  out.append(text);
}

// The shortest fixed-point text that reads back as `value`, with at least 6 decimals.
std::string FrameTimeText(double value) {
  char buffer[400];
  const auto [end, error] =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed);
  if (error != std::errc()) throw Error("BVH writer: cannot format the frame time");
  std::string text(buffer, end - buffer);
  const size_t dot = text.find('.');
  const size_t decimals = dot == std::string::npos ? 0 : text.size() - dot - 1;
  if (dot == std::string::npos) text += '.';
  if (decimals < 6) text.append(6 - decimals, '0');
  return text;
}

// Offsets are checked by ValidateSkeleton.
void AppendOffset(std::string& out, const Eigen::Vector3d& offset) {
  out += "OFFSET";
  for (int i = 0; i < 3; ++i) {
    out += ' ';
    AppendFixed6(out, offset[i]);
  }
  out += '\n';
}

// Recursive, but ValidateSkeleton has bounded the depth to kMaxSkeletonDepth.
void AppendJoint(std::string& out, const Skeleton& skeleton,
                 const std::vector<std::vector<int>>& children, int j, int depth) {
  const Joint& joint = skeleton.joints[j];
  const std::string indent(depth, '\t');
  out += indent;
  out += joint.parent < 0 ? "ROOT " : "JOINT ";
  out += joint.name;
  out += '\n';
  out += indent + "{\n";
  out += indent + '\t';
  AppendOffset(out, joint.offset);
  out += indent + "\tCHANNELS " + std::to_string(joint.channels.size());
  for (const Channel& channel : joint.channels) {
    out += ' ';
    out += ChannelName(channel);
  }
  out += '\n';
  for (int child : children[j]) AppendJoint(out, skeleton, children, child, depth + 1);
  if (joint.end_site) {
    out += indent + "\tEnd Site\n";
    out += indent + "\t{\n";
    out += indent + "\t\t";
    AppendOffset(out, *joint.end_site);
    out += indent + "\t}\n";
  }
  out += indent + "}\n";
}

}  // namespace

Motion ParseBvh(const std::string& text, const std::string& source_name) {
  Lexer lexer(text, source_name);
  Motion motion;
  HierarchyParser(&lexer, &motion.skeleton).Parse();
  ParseMotion(lexer, motion);
  return motion;
}

Motion ReadBvhFile(const std::string& path) {
  return ParseBvh(ReadWholeFile(path), path == "-" ? "<stdin>" : path);
}

std::string FormatBvh(const Motion& motion) {
  const Skeleton& skeleton = motion.skeleton;
  // Only what the reader accepts (names, channels, depth, offsets), so silk reads back what it
  // writes.
  ValidateSkeleton(skeleton, "BVH writer");
  const int joint_count = skeleton.joint_count();
  const int channel_count = skeleton.channel_count();
  if (motion.frame_count <= 0) throw Error("BVH writer: the motion has no frames");
  if (motion.values.size() != static_cast<size_t>(motion.frame_count) * channel_count) {
    throw Error("BVH writer: " + std::to_string(motion.values.size()) + " values for " +
                std::to_string(motion.frame_count) + " frames of " + std::to_string(channel_count) +
                " channels");
  }
  if (!(motion.frame_time > 0.0) || !std::isfinite(motion.frame_time)) {
    throw Error("BVH writer: frame time must be > 0");
  }
  std::vector<std::vector<int>> children(joint_count);
  for (int j = 0; j < joint_count; ++j) {
    const int parent = skeleton.joints[j].parent;
    if (parent >= 0) children[parent].push_back(j);
  }
  std::string out;
  out.reserve(4096 + static_cast<size_t>(motion.frame_count) * channel_count * 12);
  out += "HIERARCHY\n";
  for (int j = 0; j < joint_count; ++j) {
    if (skeleton.joints[j].parent < 0) AppendJoint(out, skeleton, children, j, 0);
  }
  out += "MOTION\n";
  out += "Frames: " + std::to_string(motion.frame_count) + "\n";
  out += "Frame Time: " + FrameTimeText(motion.frame_time) + "\n";
  for (int f = 0; f < motion.frame_count; ++f) {
    const double* values = motion.frame(f);
    for (int c = 0; c < channel_count; ++c) {
      if (c > 0) out += ' ';
      if (!FitsFloat32(values[c])) {
        throw Error("BVH writer: frame " + std::to_string(f) + " channel " + std::to_string(c) +
                    " is not finite or beyond float32");
      }
      AppendFixed6(out, values[c]);
    }
    out += '\n';
  }
  return out;
}

void WriteBvhFile(const std::string& path, const Motion& motion) {
  WriteFileAtomically(path, FormatBvh(motion));
}

bool LooksLikeBvh(const std::string& bytes) {
  std::string_view text(bytes);
  if (StartsWithBom(text)) text.remove_prefix(3);
  size_t pos = 0;
  while (pos < text.size() && (IsSpace(text[pos]) || text[pos] == '\n')) ++pos;
  return text.substr(pos, 9) == "HIERARCHY";
}

}  // namespace silk
