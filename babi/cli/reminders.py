"""`babi reminders [list|cancel ID] [--json]`: the agenda, straight from its file.

It reads the SQLite file the daemon writes (WAL lets both at once), so it works whether
or not the daemon runs, and imports only the store: it answers in tens of milliseconds.
A cancel here is seen by the daemon: an item fires only if it is still pending.
"""

from __future__ import annotations

import argparse
import json
import time
from datetime import datetime
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("reminders", help="list or cancel reminders, timers, alarms and the schedule")
    parser.add_argument("--config", type=Path, help="config file, for daemon.state_dir")
    parser.add_argument("--json", action="store_true", help="print JSON")
    sub = parser.add_subparsers(dest="reminders_command", metavar="ACTION")
    p_list = sub.add_parser("list", help="pending items, soonest first (default)")
    p_list.add_argument("--all", action="store_true", help="also the done and cancelled ones")
    p_list.add_argument("--json", action="store_true", help="print JSON")
    p_cancel = sub.add_parser("cancel", help="cancel one item by its ID")
    p_cancel.add_argument("id", type=int)
    p_cancel.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=_main, reminders_command=None, all=False)


def _main(args: argparse.Namespace) -> int:
    from babi.secretary.store import Agenda, agenda_path
    from babi.state import state_dir_of_file

    path = agenda_path(state_dir_of_file(args.config))
    if args.reminders_command == "cancel":
        with Agenda(path) as agenda:
            item = agenda.cancel(args.id)
        if args.json:
            print(json.dumps({"cancelled": item.as_dict()}, ensure_ascii=False))
        else:
            print(f"cancelled {item.kind} {item.id}: {item.text}")
        return 0
    if not path.exists():
        items = []
    else:
        with Agenda(path) as agenda:
            items = agenda.all() if args.all else agenda.pending(limit=100000)
    if args.json:
        print(json.dumps({"agenda": str(path), "items": [i.as_dict() for i in items]}, ensure_ascii=False))
        return 0
    if not items:
        print(f"nothing pending ({path})")
        return 0
    now = time.time()
    for item in items:
        due = datetime.fromtimestamp(item.due).astimezone().strftime("%Y-%m-%d %H:%M:%S")
        state = "" if item.state == "pending" else f" [{item.state}{', late' if item.late else ''}]"
        when = "overdue" if item.state == "pending" and item.due <= now else ""
        print(f"{item.id:>6}  {item.kind:<8}  {due}  {item.language}  {item.text}{state}{'  ' + when if when else ''}")
    return 0
