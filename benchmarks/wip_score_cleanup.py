import sys, time; sys.path.insert(0,'/work/wt-feet/tests')
from skate_measures import *
import ik_viewer as ik
from ik_viewer.edit import clean_foot_skate, detect_contacts
import os
CMU=0.0254/0.45
clips=[('cmu_11','/work/shared/asf_amc/cmu_11/11.asf','/work/shared/asf_amc/cmu_11/11_01.amc',CMU_LEGS),
 ('cmu_07','/work/shared/asf_amc/cmu_07/07-walk.asf','/work/shared/asf_amc/cmu_07/07_05-walk.amc',CMU_LEGS),
 ('charleston','/work/shared/asf_amc/charleston/charleston.asf','/work/shared/asf_amc/charleston/charleston1.amc',CMU_LEGS),
 ('running','/work/shared/asf_amc/nctu_hw3/skeleton.asf','/work/shared/asf_amc/nctu_hw2/running.amc',CMU_LEGS),
 ('cmu_bvh','/work/shared/bvh/cmu_12_01_walk.bvh',None,MOTIONBUILDER_LEGS)]
for name,a,m,legs in clips:
    if m: s=ik.load_asf(a); mo=ik.load_amc(m,s)
    else: s,mo=ik.load_bvh(a)
    t=time.perf_counter(); pts=None if os.environ.get('X_PTS','all')=='all' else [b for b in legs.bones if b[-4:] in ('foot','toes','Foot','Base')]
    out,rep=clean_foot_skate(s,mo,detect_contacts(s,mo,pts,fps=120.0),root=os.environ.get("X_ROOT","1")=="1"); dt=time.perf_counter()-t
    sc=score(s,mo,out,legs,CMU,120.0)
    print(f"{name:10s} F={len(mo):4d} cut={sc.cut:.3f} acc99={sc.acc99:.2f} acc999={sc.acc999:.2f} upper99={sc.upper99:.3f} straight={sc.straightened:.3f} slide0={sc.slide_before_m:.3f}m  {dt:.2f}s")
