#!/usr/bin/env python3
"""The house rules that a script can check (scripts/check-house.sh; make test runs it before
the build, in seconds; exit 1 on any breach, naming the place and the rule):
- core/ includes no GL, GLFW, ImGui or GTK header, and nothing from ui/ or app/;
- core/io/ includes no other core/ folder (the readers and writers sit at the bottom);
- ui/render/ includes nothing from ImGui or GLFW (it is OpenGL and OSMesa only);
- core/ messages name no command-line flag ("--board"): the CLI maps core's field names
  to its flags (app/cli.cpp), so core reads the same in the editor;
- a function tells one step: at most 90 lines, except the few listed in LONG below, which
  may not grow (carve them when you touch them), and table literals marked by a comment
  line `// house: table` right above them (counted and listed);
- third_party/ holds CMake glue only, no copied source;
- the README's test count is the suite's (TEST macros, the CLI tests and the fuzz
  replays of tests/CMakeLists.txt: what ctest -N lists).
usage: check-house.py"""
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
LIMIT = 90
# Functions longer than LIMIT when the check came in, and their length then: not to grow.
LONG = {}
TABLE_MARK = "// house: table"
FORBIDDEN_IN_CORE = re.compile(r'#\s*include\s*[<"](GL/|GLFW/|imgui|gtk/|glad|epoxy|ui/|app/)')
INCLUDE = re.compile(r'#\s*include\s*"([^"]+)"')
FLAG_IN_STRING = re.compile(r'"[^"\n]*\s--[a-z][a-z-]+')
SIGNATURE_END = re.compile(r"\)\s*(const)?\s*(noexcept)?\s*(override)?\s*(->\s*[\w:<>, ]+)?\s*\{\s*$")


def sources(*dirs):
    for d in dirs:
        for p in sorted((ROOT / d).rglob("*")):
            if p.suffix in (".cpp", ".h") and p.is_file():
                yield p


def function_name(header_lines):
    text = " ".join(header_lines)
    m = re.search(r"([~\w]+(?:::[~\w]+)*)\s*\(", text)
    return m.group(1).split("::")[-1] if m else "?"


def long_functions(path):
    """Top-level function bodies: a declaration that starts in column 0 (its signature may
    run over several lines) and whose body's closing brace is in column 0 (clang-format)."""
    lines = path.read_text(encoding="utf-8", errors="replace").split("\n")
    skip = ("//", "#", "}", "namespace", "struct", "class", "enum", "using", "template", "static_assert", "extern")
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        if not line or line[0].isspace() or line.startswith(skip) or "(" not in line or "=" in line.split("(")[0]:
            i += 1
            continue
        j = i  # the signature: up to the line that opens the body, or a declaration's ';'
        while j < len(lines) and not lines[j].rstrip().endswith(("{", ";")) and j - i < 12:
            j += 1
        if j >= len(lines) or not lines[j].rstrip().endswith("{") or not SIGNATURE_END.search(lines[j]):
            i = j + 1
            continue
        k = j + 1
        while k < len(lines) and not lines[k].startswith("}"):
            k += 1
        marked = i > 0 and lines[i - 1].strip() == TABLE_MARK
        out.append((function_name([line]), i + 1, k - i + 1, marked))
        i = k + 1
    return out


def suite_size():
    """What ctest -N lists: the gtest cases, the CLI tests, a fuzz replay a target."""
    cases = sum(len(re.findall(r"^TEST(?:_F)?\(", p.read_text(encoding="utf-8"), re.M)) for p in (ROOT / "tests").glob("*.cpp"))
    cmake = (ROOT / "tests" / "CMakeLists.txt").read_text(encoding="utf-8")
    cli = len(re.findall(r"^add_test\(NAME cli\.", cmake, re.M))
    fuzz = re.search(r"set\(FACERIG_FUZZ_TARGETS ([^)]*)\)", cmake)
    return cases + cli + (len(fuzz.group(1).split()) if fuzz else 0)


def main():
    problems = []
    for p in sources("core"):
        rel = p.relative_to(ROOT)
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").split("\n"), 1):
            if FORBIDDEN_IN_CORE.search(line):
                problems.append(f"{rel}:{n}: core includes the GUI or the program: {line.strip()}")
            m = INCLUDE.search(line)
            if str(rel).startswith("core/io/") and m and m.group(1).startswith("core/") and \
                    not m.group(1).startswith("core/io/") and m.group(1).count("/") > 1:
                problems.append(f"{rel}:{n}: core/io includes another core folder: {line.strip()}")
            code = line.split("//")[0]
            if FLAG_IN_STRING.search(code):
                problems.append(f"{rel}:{n}: a command-line flag in a core message (name the field; app/cli.cpp maps it): {line.strip()}")
    seen_long, tables = {}, []
    for p in sources("core", "app", "ui"):
        rel = str(p.relative_to(ROOT))
        for name, line, length, marked in long_functions(p):
            if length <= LIMIT:
                continue
            key = f"{rel}:{name}"
            if marked:
                tables.append(f"{key} ({length} lines)")
                continue
            allowed = LONG.get(key)
            seen_long[key] = length
            if allowed is None:
                problems.append(f"{rel}:{line}: {name} is {length} lines (at most {LIMIT}: one step a function)")
            elif length > allowed:
                problems.append(f"{rel}:{line}: {name} grew to {length} lines (was {allowed}; carve it)")
    for key in LONG:
        if key not in seen_long:
            print(f"check-house: {key} is now within {LIMIT} lines: take it off LONG in scripts/check-house.py", file=sys.stderr)
    for p in sources("ui/render"):
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").split("\n"), 1):
            if re.search(r'#\s*include\s*[<"](imgui|GLFW/)', line):
                problems.append(f"{p.relative_to(ROOT)}:{n}: ui/render includes ImGui or GLFW: {line.strip()}")
    for p in sorted((ROOT / "third_party").rglob("*")):
        if p.is_file() and p.name != "CMakeLists.txt" and p.suffix not in (".cmake", ".md"):
            problems.append(f"{p.relative_to(ROOT)}: third_party/ holds CMake glue only")
    readme = re.search(r"The suite is (\d+) ctest tests", (ROOT / "README.md").read_text(encoding="utf-8"))
    if readme and int(readme.group(1)) != suite_size():
        problems.append(f"README.md: says {readme.group(1)} ctest tests, the suite has {suite_size()}")
    if tables:
        print(f"check-house: {len(tables)} table literal(s) over {LIMIT} lines: {', '.join(tables)}", file=sys.stderr)
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        print(f"check-house: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print("check-house: clean", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
