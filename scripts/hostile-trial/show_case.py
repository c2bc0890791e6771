import json,sys
r=json.load(open(sys.argv[1]))
ids=set(int(x) for x in sys.argv[2].split(','))
for c in r['results']:
    if c['id'] in ids:
        print('=====',c['id'],c['name'],c['verdict'],c['reasons'])
        for s in c['steps']:
            print('  $',' '.join(s['argv'][1:])[:200], '->', s['exit'], s['secs'])
            if s['stdout_head']: print('   OUT:', repr(s['stdout_head'][:500]))
            if s['stderr_head']: print('   ERR:', repr(s['stderr_head'][:700]))
