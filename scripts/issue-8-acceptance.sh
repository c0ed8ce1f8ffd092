#!/bin/bash
# Issue 8 acceptance: the AI duty cycle 3,12 for 33 s, 8 bots and a late
# joiner for 40 s through the lossy relay, checked against the stop line.
# usage: scripts/issue-8-acceptance.sh LOSS PORT (needs release builds of
# crumple-server and crumple-client; writes /tmp/acc/LOSS/)
set -u
loss=$1; port=$2; d=/tmp/acc/$loss; mkdir -p $d; rm -f $d/*
target/release/crumple-server --bind 127.0.0.1:$port --cert-out $d --ai-duty 3,12 --ai-seconds 33 --max-ticks 2530 > $d/server.out 2> $d/server.err &
sleep 2
target/release/crumple-client bot --server 127.0.0.1:$port --cert-sha256-file $d/cert.sha256 --bots 8 --seconds 40 --settle-s 8 --late-join-after 12 --impair loss=$loss,reorder=0.15,duplicate=0.1,seed=7 --expect $d/server.out --report $d/report.json > $d/bot.out 2> $d/bot.err
echo "loss $loss exit $?"
tail -1 $d/bot.err
python3 -c "
import json;d=json.load(open('$d/report.json'));print('problems', d['problems'][:4])
s=sorted(b['max_staleness_s'] for b in d['bots'])
print('max_staleness_s', [round(x,3) for x in s])
print('reconnects', [b['reconnects'] for b in d['bots']], 'handshake_retries', [b['handshake_retries'] for b in d['bots']], 'closed', [b['closed'] for b in d['bots'] if b['closed']])
"
