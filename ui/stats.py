"""--stats FILE: one row a frame, as JSON lines (the default) or, for a name ending in .csv, as
CSV for spreadsheets and scripts: a header from the first row's keys, list values (a wind
vector, say) joined with spaces, and keys that appear later (a copy that tore) added as
columns at the end by rewriting the header."""
import csv
import json


def open_stats(path):
    if path is None:
        return None
    return CsvStats(path) if path.lower().endswith(".csv") else JsonStats(path)


class JsonStats:
    def __init__(self, path):
        self.f = open(path, "w")

    def write(self, row):
        self.f.write(json.dumps(row) + "\n")
        self.f.flush()

    def close(self):
        self.f.close()


class CsvStats:
    def __init__(self, path):
        self.path, self.keys, self.rows = path, None, []
        self.f = open(path, "w", newline="")

    @staticmethod
    def cell(v):
        return " ".join(str(x) for x in v) if isinstance(v, (list, tuple)) else v

    def write(self, row):
        row = {k: self.cell(v) for k, v in row.items()}
        self.rows.append(row)
        new = [k for k in row if self.keys is None or k not in self.keys]
        if self.keys is None or new:          # (re)write with the wider header
            self.keys = (self.keys or []) + new
            self.f.seek(0)
            self.f.truncate()
            self.writer = csv.DictWriter(self.f, fieldnames=self.keys, restval="")
            self.writer.writeheader()
            self.writer.writerows(self.rows)
        else:
            self.writer.writerow(row)
        self.f.flush()

    def close(self):
        self.f.close()
