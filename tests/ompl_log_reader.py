"""An independent reader of OMPL's benchmark log format, for the tests.

It follows the parsing rules of OMPL's ``scripts/ompl_benchmark_statistics.py``
(``readBenchmarkLog``, OMPL 1.7) and builds the same SQLite tables it builds, so a log that
loads here loads there (and into Planner Arena, which reads that database):

- ``experiments`` (id, name, totaltime, timelimit, memorylimit, runcount, version, hostname,
  cpuinfo, date, seed, setup), plus one column per experiment property;
- ``plannerConfigs`` (id, name, settings);
- ``enums`` (name, value, description);
- ``runs`` (id, experimentid, plannerid), plus one column per run property;
- ``progress`` (runid, time), plus one column per progress property.

The rules, line by line (tokens are whitespace-separated):

1. optional ``<library> version <version>`` (tokens[1] == "version"); else "OMPL 0.0.0";
2. ``Experiment <name>``: the name is the last token;
3. optional ``<n> experiment properties``, then n lines ``<name words> <TYPE> = <value>``
   (the name's words are joined without spaces, '-' becomes '_');
4. ``Running on <host>`` (last token); ``Starting at <date>`` (everything after two words);
5. the setup between ``<<<|`` and ``|>>>`` (required), then optionally the CPU information in
   another such block;
6. ``<seed> is the random seed``, ``<t> seconds per run``, ``<m> MB per run``, optional
   ``<n> runs per planner``, ``<t> seconds spent to collect the data``;
7. optional ``<k> enum type``, then k lines ``name|description 0|description 1|...``;
8. ``<n> planners``; per planner: its name line; ``<k> common properties`` and k lines (the
   settings are those lines, each with its newline and a ';'); ``<p> properties for each run``
   and p lines ``<name words> <TYPE>`` (words joined by '_'); ``<r> runs`` and r lines of values
   separated by ``'; '`` with a trailing ``'; '`` (empty, ``nan`` and ``inf`` become NULL);
   then either ``.`` or ``<q> progress properties for each run``, q names, ``<r> runs`` and r
   lines of samples ``v1,v2,...,;v1,v2,...,;`` and the closing ``.``.

Column names go into the SQL unquoted, as the script puts them, so a property name the script
could not store fails here too. Errors are ``LogFormatError`` naming the line.
"""

from __future__ import annotations

import sqlite3

SCHEMA = """
CREATE TABLE IF NOT EXISTS experiments
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL, timelimit REAL,
     memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024),
     cpuinfo TEXT, date DATETIME, seed VARCHAR(24), setup TEXT);
CREATE TABLE IF NOT EXISTS plannerConfigs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, settings TEXT);
CREATE TABLE IF NOT EXISTS enums
    (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE IF NOT EXISTS runs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
     FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
     FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS progress
    (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
     FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""


class LogFormatError(ValueError):
    pass


class _Lines:
    """The log's lines with a cursor (lines keep their newline, as readline() gives them)."""

    def __init__(self, text: str):
        self.lines = text.splitlines(keepends=True)
        self.i = 0

    def peek(self) -> str:
        return self.lines[self.i] if self.i < len(self.lines) else ""

    def next(self) -> str:
        line = self.peek()
        self.i += 1
        return line

    def fail(self, what: str) -> LogFormatError:
        return LogFormatError(f"line {self.i}: {what}: {self.lines[self.i - 1]!r}"
                              if 0 < self.i <= len(self.lines) else f"end of log: {what}")

    def value(self, index: int, expect: dict[int, str], what: str, optional: bool = False):
        """Token ``index`` of the next line if its tokens at the keys of ``expect`` match."""
        tokens = self.peek().split()
        try:
            ok = all(tokens[k] == v for k, v in expect.items())
        except IndexError:
            ok = False
        if not ok:
            if optional:
                return None
            self.i += 1
            raise self.fail(f"expected {what}")
        self.i += 1
        return tokens[index]

    def block(self, optional: bool = False):
        """The text between '<<<|' and '|>>>' lines."""
        if not self.peek().startswith("<<<|"):
            if optional:
                return None
            self.i += 1
            raise self.fail("expected '<<<|'")
        self.i += 1
        text = ""
        while not self.peek().startswith("|>>>"):
            if self.i >= len(self.lines):
                raise self.fail("missing '|>>>'")
            text += self.next()
        self.i += 1
        return text


def _columns(c, table: str) -> list[str]:
    c.execute(f"PRAGMA table_info({table})")
    return [row[1] for row in c.fetchall()]


def _read_properties(c, f, table: str, count: int, names: list[str]) -> None:
    """Read ``count`` "<name words> <TYPE>" lines, adding each new column to ``table`` and its
    name to ``names`` (as ompl_benchmark_statistics.py does for runs and progress)."""
    have = _columns(c, table)
    for _ in range(count):
        words = f.next().split()
        prop, kind = "_".join(words[:-1]), words[-1]
        if prop not in have:
            c.execute(f"ALTER TABLE {table} ADD {prop} {kind}")
            have.append(prop)
        names.append(prop)


def _value(x: str):
    return None if not x or x in ("nan", "inf") else x


def read_log(text: str, conn: sqlite3.Connection | None = None) -> sqlite3.Connection:
    """Load one benchmark log (its text) into ``conn`` (a new in-memory database if None)."""
    conn = conn or sqlite3.connect(":memory:")
    c = conn.cursor()
    c.execute("PRAGMA FOREIGN_KEYS = ON")
    c.executescript(SCHEMA)
    f = _Lines(text)

    tokens = f.peek().split()
    if len(tokens) > 1 and tokens[1] == "version":
        version = f"{tokens[0]} {tokens[-1]}"
        f.i += 1
    else:
        version = "OMPL 0.0.0"  # what the script sets to make Planner Arena happy
    name = f.value(-1, {0: "Experiment"}, "'Experiment <name>'")
    n_props = int(f.value(0, {-2: "experiment", -1: "properties"}, "", optional=True) or 0)
    props = {}
    for _ in range(n_props):
        entry = f.next().strip().split(" = ")
        words = entry[0].split(" ")
        props["".join(words[:-1]).replace("-", "_")] = (entry[1], words[-1])
    have = _columns(c, "experiments")
    for key in sorted(props):
        if key not in have:
            c.execute(f"ALTER TABLE experiments ADD {key} {props[key][1]}")
    host = f.value(-1, {0: "Running"}, "'Running on <host>'")
    line = f.next()
    if not line.startswith("Starting"):
        raise f.fail("expected 'Starting at <date>'")
    date = " ".join(line.split()[2:])
    setup = f.block()
    cpuinfo = f.block(optional=True)
    seed = f.value(0, {-2: "random", -1: "seed"}, "'<seed> is the random seed'")
    timelimit = float(f.value(0, {-3: "seconds", -2: "per", -1: "run"}, "time limit"))
    memorylimit = float(f.value(0, {-3: "MB", -2: "per", -1: "run"}, "memory limit"))
    runs_or_none = f.value(0, {-3: "runs", -2: "per", -1: "planner"}, "", optional=True)
    runcount = int(runs_or_none) if runs_or_none is not None else -1
    totaltime = float(f.value(0, {-3: "collect", -2: "the", -1: "data"}, "total time"))
    n_enums = int(f.value(0, {-2: "enum"}, "", optional=True) or 0)
    for _ in range(n_enums):
        enum = f.next().rstrip("\n").split("|")
        c.execute("SELECT * FROM enums WHERE name IS ?", (enum[0],))
        if c.fetchone() is None:
            for j, desc in enumerate(enum[1:]):
                c.execute("INSERT INTO enums VALUES (?,?,?)", (enum[0], j, desc))
    cols = ["name", "totaltime", "timelimit", "memorylimit", "runcount", "version", "hostname",
            "cpuinfo", "date", "seed", "setup", *props]
    vals = [name, totaltime, timelimit, memorylimit, runcount, version, host, cpuinfo, date,
            seed, setup, *[v for v, _ in props.values()]]
    c.execute(f"INSERT INTO experiments ({','.join(cols)}) VALUES ({','.join('?' * len(vals))})",
              vals)
    experiment = c.lastrowid

    n_planners = int(f.value(0, {-1: "planners"}, "'<n> planners'"))
    for _ in range(n_planners):
        planner = f.next().rstrip("\n")
        n_common = int(f.next().split()[0])
        settings = "".join(f.next() + ";" for _ in range(n_common))
        c.execute("SELECT id FROM plannerConfigs WHERE (name=? AND settings=?)",
                  (planner, settings))
        row = c.fetchone()
        if row is None:
            c.execute("INSERT INTO plannerConfigs VALUES (?,?,?)", (None, planner, settings))
            planner_id = c.lastrowid
        else:
            planner_id = row[0]
        names = ["experimentid", "plannerid"]
        _read_properties(c, f, "runs", int(f.next().split()[0]), names)
        insert = f"INSERT INTO runs ({','.join(names)}) VALUES ({','.join('?' * len(names))})"
        run_ids = []
        for _ in range(int(f.next().split()[0])):
            values = [_value(x) for x in f.next().split("; ")[:-1]]
            if len(values) != len(names) - 2:
                raise f.fail(f"expected {len(names) - 2} values")
            c.execute(insert, (experiment, planner_id, *values))
            run_ids.append(c.lastrowid)
        line = f.next().strip()
        if line == ".":
            continue
        names = ["runid"]
        _read_properties(c, f, "progress", int(line.split()[0]), names)
        insert = (f"INSERT INTO progress ({','.join(names)}) VALUES "
                  f"({','.join('?' * len(names))})")
        for j in range(int(f.next().split()[0])):
            for sample in f.next().split(";")[:-1]:
                values = [_value(x) for x in sample.split(",")[:-1]]
                try:
                    c.execute(insert, (run_ids[j], *values))
                except sqlite3.IntegrityError:  # a repeated time stamp, as the script skips
                    pass
        if f.next().strip() != ".":
            raise f.fail("expected '.' after the progress data")
    conn.commit()
    return conn
