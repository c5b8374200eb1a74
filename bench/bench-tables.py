#!/usr/bin/env python3
"""Markdown tables from an `svi bench` result (docs/bench.md quotes them).

    python3 bench/bench-tables.py OUT/bench.json

Per scene: the lit reference; per technique the model's own floor against
it (its most exact setting's distance to the lit reference), its best run
against the lit reference, and the fastest run within 5 % of its own
reference; then every --quality auto choice with its distance from the front.
"""
import json
import sys


def fmt(x, digits=3):
    return "-" if x is None else f"{x:.{digits}g}"


def main(path):
    with open(path) as f:
        bench = json.load(f)
    print(f"Machine: {bench['machine']}; device: {bench['device']}; commit {bench['commit']}; "
          f"{bench['seconds']:.0f} s in all.\n")
    for s in bench["scenes"]:
        ref = s["lit_reference"]
        print(f"**{s['name']}** ({s['store']}, tf {s['transfer_function']}): lit reference path "
              f"{ref['spp']} spp in {ref['seconds']:.1f} s, its own noise {fmt(ref['noise_relative_rmse'])} relative RMSE.\n")
        print("| technique | own reference: setting, its distance to the lit reference (RMSE / SSIM) "
              "| best against the lit reference: setting, time, RMSE, SSIM | fastest within 5 % of its own reference |")
        print("|---|---|---|---|")
        techniques = []
        for r in s["runs"]:
            if r["technique"] not in techniques:
                techniques.append(r["technique"])
        for t in techniques:
            runs = [r for r in s["runs"] if r["technique"] == t and "auto" not in r]
            own = s["own_references"].get(t)
            own_text = (f"{own['setting']}: {fmt(own['error_lit']['relative_rmse'])} / {fmt(own['error_lit']['ssim'])}"
                        if own else "the lit reference itself")
            best = min(runs, key=lambda r: r["error"]["lit"]["relative_rmse"] or 1e9)
            best_text = (f"{best['setting']}, {best['image_seconds']:.2f} s, "
                         f"{fmt(best['error']['lit']['relative_rmse'])}, {fmt(best['error']['lit']['ssim'])}")
            good = [r for r in runs if (r["error"]["own"]["relative_rmse"] or 1e9) <= 0.05]
            fast = min(good, key=lambda r: r["image_seconds"]) if good else None
            fast_text = (f"{fast['setting']}, {fast['image_seconds']:.2f} s ({fmt(fast['error']['own']['relative_rmse'])})"
                         if fast else "none")
            print(f"| {t} | {own_text} | {best_text} | {fast_text} |")
        print()
    print("| scene | technique | target | choice | error predicted | reached | time (s) | time / the front's at that error | MiB | choosing (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for s in bench["scenes"]:
        for r in s["runs"]:
            a = r.get("auto")
            if not a:
                continue
            ratio = a["front_time_ratio"]
            print(f"| {s['name']} | {r['technique']} | {a['target_error']:g} | {r['setting'].split(': ', 1)[1]} "
                  f"| {fmt(a['predicted_error'])} | {fmt(r['error']['own']['relative_rmse'])} | {r['image_seconds']:.2f} "
                  f"| {fmt(ratio, 2) if ratio is not None else 'below the front'} | {r['accounted_bytes'] / 2**20:.1f} "
                  f"| {a['choose_seconds']:.1f} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
