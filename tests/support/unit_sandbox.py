"""Run a command under a unit file's hardening, directive by directive, without systemd as PID 1.

This is a launcher for Debian's /usr/bin/python3 (it has the libseccomp binding, package
python3-seccomp), started inside ``unshare --mount``. It reads the unit and does what
systemd would do before it execs the daemon, for the directives the unit sets:

- ProtectProc=invisible, ProcSubset=pid: a fresh /proc mounted ``hidepid=invisible,subset=pid``
- PrivateMounts=yes: the mount namespace itself
- UMask=
- User=/Group= with no supplementary groups, NoNewPrivileges=yes; with UID 0,
  CapabilityBoundingSet= instead (root with no capabilities cannot pass a file's
  permissions either), for a Python that only root may run
- SystemCallFilter= (the sets as this host's systemd-analyze lists them), with
  SystemCallErrorNumber=EPERM
- MemoryDenyWriteExecute=yes: mmap with PROT_WRITE|PROT_EXEC, mprotect/pkey_mprotect adding
  PROT_EXEC and shmat with SHM_EXEC fail, as systemd's seccomp rules make them
- RestrictAddressFamilies=: socket() of any other family fails

Usage: unshare --mount --propagation private /usr/bin/python3 unit_sandbox.py UNIT UID GID -- COMMAND...
"""

from __future__ import annotations

import ctypes
import errno
import os
import socket
import subprocess
import sys

import seccomp

PROT_WRITE, PROT_EXEC, SHM_EXEC = 0x2, 0x4, 0o100000
PR_CAPBSET_DROP = 24
GUARDED = {"mmap", "mmap2", "mprotect", "pkey_mprotect", "shmat", "socket"}


def service_settings(unit: str) -> dict[str, list[str]]:
    """Each [Service] key's values, in order (a key may be given more than once)."""
    settings: dict[str, list[str]] = {}
    section = ""
    with open(unit, encoding="utf-8") as file:
        lines = file.read().splitlines()
    for raw in lines:
        line = raw.strip()
        if line.startswith("["):
            section = line
        elif section == "[Service]" and "=" in line and not line.startswith("#"):
            key, value = line.split("=", 1)
            settings.setdefault(key, []).append(value)
    return settings


def syscall_sets() -> dict[str, list[str]]:
    out = subprocess.run(["systemd-analyze", "syscall-filter"], capture_output=True, text=True, check=True).stdout
    sets: dict[str, list[str]] = {}
    current = None
    for line in out.splitlines():
        if line.startswith("@"):
            current = line.strip()
            sets[current] = []
        elif current and line.strip() and not line.strip().startswith("#"):
            sets[current].append(line.strip())
    return sets


def expand(name: str, sets: dict[str, list[str]], seen: set[str] | None = None) -> set[str]:
    seen = seen if seen is not None else set()
    if name in seen:
        return set()
    seen.add(name)
    found: set[str] = set()
    for member in sets.get(name, []):
        found |= expand(member, sets, seen) if member.startswith("@") else {member}
    return found


def build_filter(settings: dict[str, list[str]]) -> seccomp.SyscallFilter:
    sets = syscall_sets()
    allowed: set[str] = set()
    for value in settings.get("SystemCallFilter", []):
        names = value.removeprefix("~").split()
        members = set().union(*(expand(n, sets) if n.startswith("@") else {n} for n in names))
        allowed = allowed - members if value.startswith("~") else allowed | members
    mdwe = settings.get("MemoryDenyWriteExecute", ["no"])[-1] == "yes"
    families = [getattr(socket, name) for name in " ".join(settings.get("RestrictAddressFamilies", [])).split()]
    f = seccomp.SyscallFilter(defaction=seccomp.ERRNO(errno.EPERM))
    for name in sorted(allowed - GUARDED):
        try:
            f.add_rule(seccomp.ALLOW, name)
        except (RuntimeError, ValueError, OSError):
            pass  # not a syscall of this architecture
    both = PROT_WRITE | PROT_EXEC
    if not mdwe:
        for name in ("mmap", "mmap2", "mprotect", "pkey_mprotect", "shmat"):
            if name in allowed:
                try:
                    f.add_rule(seccomp.ALLOW, name)
                except (RuntimeError, ValueError, OSError):
                    pass
    for name in ("mmap", "mmap2") if mdwe else ():
        if name in allowed:
            for ok in (0, PROT_WRITE, PROT_EXEC):
                try:
                    f.add_rule(seccomp.ALLOW, name, seccomp.Arg(2, seccomp.MASKED_EQ, both, ok))
                except (RuntimeError, ValueError, OSError):
                    pass
    for name in ("mprotect", "pkey_mprotect") if mdwe else ():
        if name in allowed:
            try:
                f.add_rule(seccomp.ALLOW, name, seccomp.Arg(2, seccomp.MASKED_EQ, PROT_EXEC, 0))
            except (RuntimeError, ValueError, OSError):
                pass
    if mdwe and "shmat" in allowed:
        f.add_rule(seccomp.ALLOW, "shmat", seccomp.Arg(2, seccomp.MASKED_EQ, SHM_EXEC, 0))
    if families:
        for family in families:
            f.add_rule(seccomp.ALLOW, "socket", seccomp.Arg(0, seccomp.EQ, family))
    else:
        f.add_rule(seccomp.ALLOW, "socket")
    return f


def main() -> None:
    unit, uid, gid = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    command = sys.argv[sys.argv.index("--") + 1 :]
    settings = service_settings(unit)
    options = []
    if settings.get("ProtectProc", [""])[-1] == "invisible":
        options.append("hidepid=invisible")
    if settings.get("ProcSubset", [""])[-1] == "pid":
        options.append("subset=pid")
    if options:
        subprocess.run(["mount", "-t", "proc", "-o", ",".join(options), "proc", "/proc"], check=True)
    os.umask(int(settings.get("UMask", ["0022"])[-1], 8))
    os.setgroups([])
    os.setresgid(gid, gid, gid)
    if uid == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        for cap in range(64):
            libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0)  # root's exec then gets no capabilities
    else:
        os.setresuid(uid, uid, uid)
    build_filter(settings).load()  # sets no_new_privs too
    os.execvp(command[0], command)


if __name__ == "__main__":
    main()
