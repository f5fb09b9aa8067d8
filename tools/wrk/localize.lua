-- wrk script: POST /v1/sites/<site>:localize with bodies cycled from a file of one JSON body per
-- line (tools/wrk/make_localize_bodies.py). Counts non-200 answers, which wrk itself does not.
--   wrk -t2 -c32 -d30s --latency -s tools/wrk/localize.lua http://127.0.0.1:8080 -- bodies.jsonl ujiindoorloc
local bodies = {}
local site = "ujiindoorloc"
local counter = 0
local non200 = 0
local threads = {}

function setup(thread)
  table.insert(threads, thread)
end

function init(args)
  local file = args[1] or "bodies.jsonl"
  site = args[2] or site
  for line in io.lines(file) do bodies[#bodies + 1] = line end
  if #bodies == 0 then error("no bodies in " .. file) end
  counter = math.random(#bodies)
end

function request()
  counter = counter % #bodies + 1
  return wrk.format("POST", "/v1/sites/" .. site .. ":localize",
                    {["Content-Type"] = "application/json"}, bodies[counter])
end

function response(status, headers, body)
  if status ~= 200 then non200 = non200 + 1 end
end

function done(summary, latency, requests)
  local bad = 0
  for _, t in ipairs(threads) do bad = bad + (t:get("non200") or 0) end
  io.write(string.format("non-200 answers: %d\n", bad))
  for _, p in ipairs({50, 90, 99, 99.9}) do
    io.write(string.format("p%g latency: %.3f ms\n", p, latency:percentile(p) / 1000))
  end
end
