// The JSON writer against RFC 8259: its escapes written out by hand here, and its output read
// back by an independent parser (Python's json module), as is every --json output of `triax`.
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "orchestrator/format/json_writer.h"

namespace triax::json {
namespace {

TEST(JsonWriter, EscapesQuotesBackslashesAndEveryControlCharacter) {
  EXPECT_EQ(json::quoted(""), R"("")");
  EXPECT_EQ(json::quoted(R"(say "hi")"), R"("say \"hi\"")");
  EXPECT_EQ(json::quoted(R"(C:\dir\file)"), R"("C:\\dir\\file")");
  EXPECT_EQ(json::quoted("a\nb\tc\rd\be\ff"), R"("a\nb\tc\rd\be\ff")");
  EXPECT_EQ(json::quoted(std::string("nul\0end", 7)), R"("nul\u0000end")");
  EXPECT_EQ(json::quoted("\x01\x1f\x7f"), "\"\\u0001\\u001f\x7f\"");  // U+007F is not a control character in JSON
  for (int c = 0; c < 0x20; ++c) {
    const std::string text = json::quoted(std::string(1, static_cast<char>(c)));
    EXPECT_EQ(text.find_first_of(std::string("\0\x01\x02\x03\x04\x05\x06\x07\x08\x09\x0a\x0b\x0c\x0d\x0e\x0f"
                                             "\x10\x11\x12\x13\x14\x15\x16\x17\x18\x19\x1a\x1b\x1c\x1d\x1e\x1f",
                                             32)),
              std::string::npos)
        << "control character " << c << " written raw";
    EXPECT_EQ(text[1], '\\') << c;
  }
  EXPECT_EQ(json::quoted("/"), R"("/")");  // a solidus may stay as it is
}

TEST(JsonWriter, LetsUtf8PassThrough) {
  EXPECT_EQ(json::quoted("Γ = 20 J/m², εa — σ′"), "\"Γ = 20 J/m², εa — σ′\"");
  EXPECT_EQ(json::quoted("\xF0\x9F\x99\x82"), "\"\xF0\x9F\x99\x82\"");  // outside the BMP: 4 bytes, unchanged
}

TEST(JsonWriter, WritesNumbersThatReadBackExactlyAndNullForNonFinite) {
  for (const double x : {0.0, -0.0, 1.0, 0.1, 1.0 / 3.0, 6.02214076e23, 4.9e-324, -1.7976931348623157e308}) {
    const std::string text = json::number(x);
    EXPECT_EQ(std::strtod(text.c_str(), nullptr), x) << text;
    EXPECT_EQ(text.find_first_of("in"), std::string::npos) << text;  // no inf, nan
  }
  EXPECT_EQ(json::number(std::numeric_limits<double>::quiet_NaN()), "null");
  EXPECT_EQ(json::number(std::numeric_limits<double>::infinity()), "null");
  EXPECT_EQ(json::number(-std::numeric_limits<double>::infinity()), "null");
}

TEST(JsonWriter, KeepsCommasAndNesting) {
  Writer w;
  w.begin_object()
      .field("n", 3)
      .field("ok", true)
      .field("name", "a\"b")
      .key("xs")
      .begin_array()
      .value(1.5)
      .null()
      .begin_object()
      .end_object()
      .end_array()
      .field("v", std::vector<double>{1.0, std::nan("")})
      .end_object();
  EXPECT_EQ(w.text(), R"({"n": 3, "ok": true, "name": "a\"b", "xs": [1.5, null, {}], "v": [1, null]})");
  EXPECT_EQ(Writer().begin_array().end_array().text(), "[]");
  EXPECT_EQ(Writer().value("top").text(), R"("top")");
}

TEST(JsonWriter, RefusesWhatWouldNotBeJson) {
  EXPECT_THROW(Writer().begin_object().value(1.0), std::logic_error);             // a value without its key
  EXPECT_THROW(Writer().begin_array().key("k"), std::logic_error);                // a key in an array
  EXPECT_THROW(Writer().begin_object().key("a").key("b"), std::logic_error);      // two keys
  EXPECT_THROW(Writer().begin_object().end_array(), std::logic_error);            // the wrong end
  EXPECT_THROW(Writer().begin_object().key("a").end_object(), std::logic_error);  // a key without value
  EXPECT_THROW((void)Writer().begin_array().text(), std::logic_error);            // not complete
  EXPECT_THROW(Writer().value(1.0).value(2.0), std::logic_error);                 // two values
}

// Python's json module, an independent RFC 8259 parser, reads what the writer wrote and compares
// the decoded string with the original bytes.
TEST(JsonWriter, PythonReadsBackEveryStringExactly) {
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "no /usr/bin/python3";
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / ("json_writer_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::string every_control;
  for (int c = 1; c < 0x20; ++c) every_control += static_cast<char>(c);
  const std::string original = "quote \" backslash \\ solidus / " + every_control + " Γ εa σ′ \xF0\x9F\x99\x82 end";
  {
    std::ofstream raw(dir / "raw.txt", std::ios::binary);
    raw << original;
    std::ofstream json(dir / "value.json", std::ios::binary);
    json << Writer()
                .begin_object()
                .field("text", original)
                .field("x", 0.1)
                .field("bad", std::nan(""))
                .end_object()
                .text();
  }
  const std::string script =
      "import json, sys; d = json.load(open(sys.argv[1], encoding='utf-8')); "
      "raw = open(sys.argv[2], encoding='utf-8', newline='').read(); "
      "sys.exit(0 if d['text'] == raw and d['x'] == 0.1 and d['bad'] is None else 1)";
  const std::string command = "/usr/bin/python3 -c \"" + script + "\" '" + (dir / "value.json").string() + "' '" +
                              (dir / "raw.txt").string() + "'";
  const int status = std::system(command.c_str());
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << command;
}

TEST(JsonWriter, EveryJsonOutputOfTriaxParses) {
  if (!std::filesystem::exists("/usr/bin/python3")) GTEST_SKIP() << "no /usr/bin/python3";
  // `triax inspect --json` is the command line's JSON output (the database's *_json columns are
  // written by the same writer).
  const std::string command = std::string("'") + TRIAX_EXECUTABLE + "' inspect '" + TRIAX_SOURCE_DIR +
                              "/bench/jammed-5206.data' --json | /usr/bin/python3 -c \"import json, sys; "
                              "d = json.load(sys.stdin); sys.exit(0 if d['particles'] == 5206 and "
                              "len(d['stress_pa']) == 3 else 1)\"";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << command;
}

}  // namespace
}  // namespace triax::json
