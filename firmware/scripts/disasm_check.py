#!/usr/bin/env python3
"""Counts f64 soft-float and libm trig calls in a firmware ELF's disassembly.

usage: disasm_check.py OBJDUMP ELF

Prints `softfloat_f64_calls=N libm_trig_calls=N` for the whole image (construction code
included) and the same for the control step: every function reachable by calls or tail
calls from `softtouch_firmware::control_step`, with the call sites listed, and
`control_step_code_bytes=N`: the size (llvm-nm, the llvm-nm next to OBJDUMP) of those
functions' code, literal pools included; not the .rodata tables they read, not the
controller's construction and validation, not the harness (simulated arm, reporting).

Then `drive_flash_bytes=N harness_code_bytes=N`: the image split into the drive's own part
and the test harness. The harness is the code reachable only through the harness's
functions (`softtouch_firmware::{run, report, fail, setup, plant, print, exit, stack_peak,
paint_stack}`, `Line`, `Timer`, `Histogram`: the touch loop with the simulated plant, the
instruction counter, the reporting over semihosting), and not from the control step or
the scenario function (`softtouch_firmware::touch::touch1`/`touch3`, which builds the
plant, the drive's model, configuration and controller). The drive's part is the rest of
the image (the two add up to the flash): vector table, `.rodata` and `.data` whole (the harness's strings included), the
control step, the construction and validation, and the scenario function itself, into
which the compiler inlined the harness's start-up (calibration, the first print lines)
and the plant's construction: an upper bound.
"""
import re
import subprocess
import sys

SOFT = re.compile(r"^__aeabi_(d\w+|[fiul]\w*2d|d2\w+)$|^__(add|sub|mul|div|eq|ne|lt|le|gt|ge|unord|fix|float|extendsf|truncdf)\w*df\w*$")
TRIG = re.compile(r"^(sin|cos|tan|sincos|asin|acos|atan|atan2)f?$|^libm::math::(sin|cos|tan|sincos|asin|acos|atan|atan2)f?(::|$)|^libm::math::k_(sin|cos|tan)f?")
FUNC = re.compile(r"^([0-9a-f]+) <(.+)>:$")
CALL = re.compile(r"\s(bl|blx|b|b\.w)\s+0x[0-9a-f]+ <([^>+]+)(\+0x[0-9a-f]+)?>")


def strip_hash(name):
    return re.sub(r"::h[0-9a-f]{16}$", "", name)


def main():
    objdump, elf = sys.argv[1], sys.argv[2]
    text = subprocess.run([objdump, "-d", "--demangle", "--no-show-raw-insn", elf],
                          check=True, capture_output=True, text=True).stdout
    calls = {}  # function -> list of callee names
    current = None
    for line in text.splitlines():
        m = FUNC.match(line)
        if m:
            current = strip_hash(m.group(2))
            calls.setdefault(current, [])
            continue
        c = CALL.search(line)
        if c and current is not None:
            callee = strip_hash(c.group(2))
            if callee != current:
                calls[current].append(callee)

    def count(names):
        soft = trig = 0
        sites = []
        for f in names:
            for callee in calls.get(f, []):
                if SOFT.match(callee):
                    soft += 1
                    sites.append((f, callee))
                elif TRIG.match(callee):
                    trig += 1
                    sites.append((f, callee))
        return soft, trig, sites

    soft, trig, _ = count(calls.keys())
    print(f"softfloat_f64_calls={soft} libm_trig_calls={trig} scope=image")
    roots = [f for f in calls if re.search(r"softtouch_firmware::control_step", f)]
    if not roots:
        print("error: no control_step symbol", file=sys.stderr)
        sys.exit(2)
    seen, todo = set(), list(roots)
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(calls.get(f, []))
    soft, trig, sites = count(seen)
    print(f"softfloat_f64_calls={soft} libm_trig_calls={trig} scope=control_step "
          f"functions={len(seen)}")
    nm = re.sub(r"objdump$", "nm", objdump)
    sizes = {}
    for line in subprocess.run([nm, "-S", "--demangle", elf], check=True,
                               capture_output=True, text=True).stdout.splitlines():
        parts = line.split(None, 3)
        if len(parts) == 4 and parts[2].lower() == "t":
            name = strip_hash(parts[3])
            sizes[name] = max(sizes.get(name, 0), int(parts[1], 16))
    print(f"control_step_code_bytes={sum(sizes.get(f, 0) for f in seen)}")
    # The drive's own part and the harness (see the module docs).
    harness_roots = re.compile(
        r"^softtouch_firmware::(run|report|fail|setup|plant|print|exit|stack_peak|paint_stack|spin)$"
        r"|^softtouch_firmware::(Line|Timer|Histogram)|^softtouch_harness::")
    drive = set(seen)
    todo = [f for f in calls if re.match(r"^softtouch_firmware::touch::touch[0-9]", f)]
    while todo:
        f = todo.pop()
        if f in drive or harness_roots.search(f):
            continue
        drive.add(f)
        todo.extend(calls.get(f, []))
    size = subprocess.run([re.sub(r"objdump$", "size", objdump), "-A", elf], check=True,
                          capture_output=True, text=True).stdout
    sections = {p[0]: int(p[1]) for p in (l.split() for l in size.splitlines())
                if len(p) == 3 and p[1].isdigit()}
    flash = sum(sections.get(k, 0) for k in (".vector_table", ".text", ".rodata", ".data"))
    harness = sum(n for f, n in sizes.items() if f not in drive)
    print(f"drive_flash_bytes={flash - harness} harness_code_bytes={harness}")
    for f, callee in sites:
        print(f"  call {callee} from {f}")
    print("  control_step calls: " + ", ".join(sorted(seen - set(roots))))
    sys.exit(0)


if __name__ == "__main__":
    main()
