# Finding the silk executable and running `silk fill`, with its stderr read line by line.

import os
import queue
import shutil
import subprocess
import threading

ADDON_DIR = os.path.dirname(os.path.abspath(__file__))


class SilkNotFound(Exception):
    pass


def find_silk(configured):
    """The silk executable: the preferences' path if set, else bin/silk next to the add-on,
    else silk on PATH. Raises SilkNotFound with the one line to report."""
    if configured:
        path = os.path.abspath(os.path.expanduser(configured))
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
        raise SilkNotFound("silk not found at %s (the add-on's preferences): set the path of "
                           "the silk executable there, or clear it to use silk on PATH" % path)
    for candidate in (os.path.join(ADDON_DIR, "bin", "silk"), os.path.join(ADDON_DIR, "silk")):
        if os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which("silk")
    if found:
        return found
    raise SilkNotFound("silk not found: put the silk executable on PATH or set its path in "
                       "Preferences > Add-ons > silk in-betweening")


def fill_command(silk, source, output, a, b, keys, options):
    """The `silk fill` command line; options is a dict of the panel's settings."""
    cmd = [silk, "fill", source, "--gap", "%d:%d" % (a, b), "-o", output]
    if options["method"] == "INTERP":
        cmd.append("--interp")
    else:
        if options.get("model"):
            cmd += ["--model", os.path.abspath(os.path.expanduser(options["model"]))]
        cmd += ["--end-correction", "on" if options["end_correction"] else "off"]
        cmd += ["--mirror-average", options["mirror_average"].lower()]
        cmd += ["--interpolation-blend",
                "on" if options.get("interpolation_blend", True) else "off"]
    if keys:
        cmd += ["--key", ",".join(str(k) for k in sorted(keys))]
    if options["root_keep"]:
        cmd += ["--root", "keep"]
    cmd += ["--foot-lock", "auto" if options["foot_lock"] else "off"]
    return cmd


class Run:
    """A running silk process; its stderr lines arrive in self.lines (a queue)."""

    def __init__(self, cmd):
        self.cmd = cmd
        self.lines = queue.Queue()
        self.stderr = []
        self.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True, errors="replace")
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stderr:
            line = line.rstrip("\r\n")
            if line:
                self.lines.put(line)

    def poll(self):
        """New stderr lines, and the exit status once silk has ended (else None)."""
        new = []
        while True:
            try:
                new.append(self.lines.get_nowait())
            except queue.Empty:
                break
        self.stderr.extend(new)
        code = self.process.poll()
        if code is not None:
            self._reader.join()
            new2 = []
            while not self.lines.empty():
                new2.append(self.lines.get_nowait())
            self.stderr.extend(new2)
            new.extend(new2)
        return new, code

    def wait(self):
        self.process.wait()
        self._reader.join()
        return self.poll()

    def cancel(self):
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(timeout=5)

    def error_line(self):
        """silk's one error line (the last line that says error), else its last line."""
        for line in reversed(self.stderr):
            if "error:" in line:
                return line
        return self.stderr[-1] if self.stderr else "silk exited with status %s" % (
            self.process.returncode,)
