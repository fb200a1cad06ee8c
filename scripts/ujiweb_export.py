#!/usr/bin/env python3
"""Export cohort rows from UJI-Hand to one file: ``ujiweb_client.py export ...``.

Usage::

    export UJIWEB_URL=https://ujihand.example.org UJIWEB_TOKEN=uji_...
    python ujiweb_client.py export summaries sex=female grasp_type=1,2 angle=mcp2_flexion \\
        --format parquet --out rom.parquet
    python ujiweb_client.py export curves start=onset end=release points=101 --out curves.csv
    python ujiweb_client.py export event-values event=contact --format csv --out contact.csv

The first argument is what to export: ``summaries`` (one row per trial x angle),
``event-values`` (trial x event x angle) or ``curves`` (trial x angle x percent). Every
``name=value`` after it is a filter of the API (``/api/v1/summaries/dictionary/`` and the
API docs list them: lab, consortium, subject_code, sex, handedness, age_min, age_max, side,
protocol, date_from, date_to, grasp_type, object_name, label, repetition, angle, group,
code_version, lowpass_hz, run, and for curves start, end, points); lists are comma-separated.
A filter the server does not know, or a bad value, is refused with the server's message.

The file is streamed to disk as it comes (any size; the server streams it too) and appears
under its name only when complete. For curves, the number of trials left out because they
lack the start or end event is printed.

Exit status: 0 on success, 1 when the server refused the request, 2 for a usage error.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import requests

WHAT = {"summaries": "summaries/", "event-values": "event-values/", "curves": "curves/"}


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="ujiweb_client.py export", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("what", choices=list(WHAT), help="what to export")
    p.add_argument("filters", nargs="*", metavar="name=value", help="filters of the API")
    p.add_argument("--format", choices=["csv", "parquet"], default=None,
                   help="default: from the file name's ending, else csv")  # fmt: skip
    p.add_argument("--out", required=True, type=Path, help="the file to write")
    p.add_argument("--url", default=os.environ.get("UJIWEB_URL"), help="server (UJIWEB_URL)")
    p.add_argument("--token", default=os.environ.get("UJIWEB_TOKEN"), help="(UJIWEB_TOKEN)")
    args = p.parse_args(argv)
    if not args.url or not args.token:
        p.error("give --url and --token (or UJIWEB_URL and UJIWEB_TOKEN)")
    params: dict[str, str] = {}
    for item in args.filters:
        name, sep, value = item.partition("=")
        if not sep or not name:
            p.error(f"filters are name=value, e.g. sex=female; got {item!r}")
        params[name] = f"{params[name]},{value}" if name in params else value
    if "format" in params:
        p.error("give the format with --format")
    args.params = params
    if args.format is None:
        args.format = "parquet" if args.out.suffix.lower() == ".parquet" else "csv"
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    url = args.url.rstrip("/") + "/api/v1/" + WHAT[args.what]
    headers = {"Authorization": f"Token {args.token}", "User-Agent": "ujiweb-client/1"}
    params = {**args.params, "format": args.format}
    with requests.get(url, params=params, headers=headers, stream=True, timeout=600) as response:
        if response.status_code >= 400:
            try:
                body = response.json()
                detail = body.get("detail", "")
                problems = [p["message"] for p in body.get("problems", [])]
            except ValueError:
                detail, problems = response.text[:300], []
            print(f"refused ({response.status_code}): {detail}", file=sys.stderr)
            for message in problems[1:]:
                print(f"    {message}", file=sys.stderr)
            return 1
        args.out.parent.mkdir(parents=True, exist_ok=True)
        partial = args.out.with_name(args.out.name + ".part")
        size = 0
        with partial.open("wb") as f:
            for block in response.iter_content(chunk_size=1 << 20):
                f.write(block)
                size += len(block)
        partial.replace(args.out)
        left_out = response.headers.get("X-Trials-Left-Out")
    print(f"{args.out}: {size:,} bytes of {args.what} ({args.format})")
    if left_out not in (None, "0"):
        print(f"{left_out} trial(s) left out: they lack the start or end event")
    return 0


if __name__ == "__main__":
    sys.exit(main())
