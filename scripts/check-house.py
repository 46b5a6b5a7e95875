#!/usr/bin/env python3
"""The house rules that a script can check (make test runs it; exit 1 on any breach):
- core/ includes no GL, GLFW, ImGui or GTK header;
- core/ messages name no command-line flag ("--board"): the CLI maps core's field names
  to its flags (app/cli.cpp), so core reads the same in the editor;
- a function tells one step: at most 90 lines, except the few listed in LONG below, which
  may not grow (carve them when you touch them);
- third_party/ holds CMake glue only, no copied source;
- the README's test count is ctest's (given the build folder).
usage: check-house.py [BUILD_DIR]"""
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
LIMIT = 90
# Functions longer than LIMIT when the check came in, and their length then: not to grow.
LONG = {
    "core/capture/calibrate.cpp:calibrate_rig": 188,
    "core/search/search.cpp:search_controls": 166,
    "core/register/session_register.cpp:run": 120,
    "core/align/rigid.cpp:align_markers": 98,
    "core/align/global_fit.cpp:fit_points_to_clouds": 94,
}
# Data, not steps: one literal each (the verb table, a help text a verb), any length.
TABLES = {
    "app/verbs.cpp:verbs",
}
FORBIDDEN_IN_CORE = re.compile(r'#\s*include\s*[<"](GL/|GLFW/|imgui|gtk/|glad|epoxy)')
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
        out.append((function_name([line]), i + 1, k - i + 1))
        i = k + 1
    return out


def main():
    build = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else None
    problems = []
    for p in sources("core"):
        rel = p.relative_to(ROOT)
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").split("\n"), 1):
            if FORBIDDEN_IN_CORE.search(line):
                problems.append(f"{rel}:{n}: core includes a GUI header: {line.strip()}")
            code = line.split("//")[0]
            if FLAG_IN_STRING.search(code):
                problems.append(f"{rel}:{n}: a command-line flag in a core message (name the field; app/cli.cpp maps it): {line.strip()}")
    seen_long = {}
    for p in sources("core", "app", "ui"):
        rel = str(p.relative_to(ROOT))
        for name, line, length in long_functions(p):
            if length <= LIMIT:
                continue
            key = f"{rel}:{name}"
            if key in TABLES:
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
    for p in sorted((ROOT / "third_party").rglob("*")):
        if p.is_file() and p.name != "CMakeLists.txt" and p.suffix not in (".cmake", ".md"):
            problems.append(f"{p.relative_to(ROOT)}: third_party/ holds CMake glue only")
    if build is not None and (build / "CTestTestfile.cmake").exists():
        listed = subprocess.run(["ctest", "-N"], cwd=build, capture_output=True, text=True).stdout
        m = re.search(r"Total Tests:\s*(\d+)", listed)
        readme = re.search(r"The suite is (\d+) ctest tests", (ROOT / "README.md").read_text(encoding="utf-8"))
        if m and readme and m.group(1) != readme.group(1):
            problems.append(f"README.md: says {readme.group(1)} ctest tests, ctest lists {m.group(1)}")
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        print(f"check-house: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print("check-house: clean", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
