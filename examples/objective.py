import json, sys

# An external objective for `ibo optimize --objective-cmd`: one JSON line in, one out.
for line in sys.stdin:                      # ibo closes stdin when it is done
    x = json.loads(line)["x"]               # {"x": [..], "iteration": n}
    try:
        y = -((x[0] - 0.3) ** 2 + (x[1] + 0.2) ** 2)   # ibo maximizes by default
        print(json.dumps({"y": y}), flush=True)
    except Exception as error:              # report failures instead of crashing
        print(json.dumps({"error": str(error)}), flush=True)
